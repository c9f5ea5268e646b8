"""The README's xarray snippet gives correctly oriented, labelled plots, and the
files read with cf-xarray (``ds.cf.axes``)."""
import re
from pathlib import Path

import numpy as np
import pytest
import xarray as xr

README = Path(__file__).resolve().parents[1] / "README.md"


def _snippet():
    text = README.read_text(encoding="utf-8")
    m = re.search(r"<!-- xarray snippet[^>]*-->\s*```python\n(.*?)```", text, re.S)
    assert m, "README.md lost its xarray snippet"
    return m.group(1)


@pytest.fixture(scope="module")
def analysed(tmp_path_factory):
    from test_analysis import _write_run

    from fpd_fv.analysis import analyze

    case = tmp_path_factory.mktemp("readme") / "case"
    _write_run(case / "output", method="fpd")
    analyze(case, figures=False)
    return case


def test_readme_snippet_plots_x_across_with_units(analysed):
    import matplotlib

    matplotlib.use("Agg", force=True)
    import matplotlib.pyplot as plt

    plt.close("all")
    code = _snippet().replace("cases/quickstart", analysed.as_posix())
    exec(compile(code, "README.md", "exec"), {})
    figs = [plt.figure(n) for n in plt.get_fignums()]
    assert len(figs) == 4
    trace, snap, flow, gp = (f.axes[0] for f in figs)
    # probe trace: time across, velocity up, lattice units in the labels
    assert trace.get_xlabel() == "time [tau]"
    assert trace.get_ylabel() == "probe x velocity [l/tau]"
    # maps: x (the drag direction) horizontal, y vertical, both in lattice spacings
    with xr.open_dataset(analysed / "output" / "fields.nc") as f:
        xs, ys = f["x_node"].values, f["y_node"].values
        assert f["vorticity"].dims == ("t", "y_node", "x_node")
    assert snap.get_xlabel() == "x [l]" and snap.get_ylabel() == "y [l]"
    assert snap.get_xlim()[0] <= xs[0] and snap.get_xlim()[1] >= xs[-1]
    assert snap.get_ylim()[0] <= ys[0] and snap.get_ylim()[1] >= ys[-1]
    with xr.open_dataset(analysed / "output" / "analysis.nc") as a:
        xr_ = a["x_rel"].values
        assert a["flow_u"].dims == ("y_rel", "x_rel")
        assert a["G_p"].dims == ("y_bin", "x_bin")
    for ax in (flow, gp):
        assert ax.get_xlabel() == "x from the probe [l]"
        assert ax.get_ylabel() == "y from the probe [l]"
    assert flow.get_xlim()[0] <= xr_[0] and flow.get_xlim()[1] >= xr_[-1]
    # colour-bar labels: short names with their (dimensionless) unit
    labels = [ax.get_ylabel() for f in figs[1:] for ax in f.axes[1:]]
    assert labels[1] == "<u> / V_p [1]" and labels[2] == "G_p [1]"
    assert all(len(line) <= 30 for lab in labels for line in lab.split("\n"))
    plt.close("all")


def test_maps_are_stored_y_then_x_with_the_values_where_they_belong(tmp_path):
    # a flow that varies along x only: in the file it changes along the last axis
    from fpd_fv.output import RunOutput

    L = 16
    out = RunOutput(tmp_path, {}, "fpd", L, [2.0], [0], 0.44, n_bins=8, fields=True)
    i = np.arange(L)[:, None] * np.ones((1, L))  # [i, j] = i: grows along x
    out.probe(1.0, 1.0, 3.0, 3.0, 0, 0, 0, 0, 0, 0)
    out.fields(1.0, i, np.zeros((L, L)), i, np.zeros((L, L)), np.ones((L, L)),
               np.ones((L, L)))
    out.means.add(1.0, np.array([[0.0, 0.0]]), np.zeros(1), i, np.zeros((L, L)))
    out.close()
    with xr.open_dataset(tmp_path / "fields.nc") as f:
        p = f["p"].isel(t=0)
        assert p.dims == ("y_center", "x_center")
        np.testing.assert_array_equal(p.sel(x_center=f["x_center"][5]).values, 5.0)
    with xr.open_dataset(tmp_path / "means.nc") as m:
        assert m["flow_u_sum"].dims == ("y_rel", "x_rel")
        assert np.all(np.diff(m["flow_u_sum"].values[0]) != 0)  # varies along x
        assert np.all(np.diff(m["flow_u_sum"].values[:, 0]) == 0)
        assert "not means" in m.attrs["contents"] and "G_p" in m.attrs["means_variables"]


def test_cf_xarray_finds_x_and_y_of_every_staggered_dimension(analysed):
    cfx = pytest.importorskip("cf_xarray")  # noqa: F841
    with xr.open_dataset(analysed / "output" / "fields.nc") as f:
        axes = f.cf.axes
        assert set(axes["X"]) == {"x_node", "x_center"}
        assert set(axes["Y"]) == {"y_node", "y_center"}
