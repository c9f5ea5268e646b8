"""fpd_fv.analysis.archive and scripts/study_maps.py: the maps and the velocity trace
of a run's analysis kept as a small netCDF (float32, 4 significant digits, the
analysis' attributes), and the figures drawn from it."""
import importlib.util
from pathlib import Path

import numpy as np
import pytest
import xarray as xr

from fpd_fv.analysis import archive


def _script():
    path = Path(__file__).resolve().parents[1] / "scripts" / "study_maps.py"
    spec = importlib.util.spec_from_file_location("study_maps", path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def _analysis(path, n=32):
    c = -0.5 * n + np.arange(n) + 0.5
    X, Y = np.meshgrid(c, c)
    r2 = X ** 2 + Y ** 2 + 4.0
    ds = xr.Dataset(
        {"flow_u": (("y_rel", "x_rel"), 1.0 / r2 + 0.1 * (X ** 2 - Y ** 2) / r2 ** 2),
         "flow_v": (("y_rel", "x_rel"), 0.2 * X * Y / r2 ** 2),
         "flow_dv": (("y_rel", "x_rel"), 0.3 + 0.0 * X),
         "relative_density": (("y_bin", "x_bin"), 1.0 + 0.01 * X),
         "G_p": (("y_bin", "x_bin"), np.exp(-r2 / 50.0)),
         "V_series": (("t_series",), 1.0 + 0.3 * np.sin(np.arange(400) / 7.0))},
        coords={"x_rel": c, "y_rel": c, "x_bin": c, "y_bin": c,
                "t_series": 2.5 * np.arange(400) + 1.25},
        attrs={"Conventions": "CF-1.11", "title": "fpd_fv analysis (fpd, L=32)",
               "a_probe": 4.0, "C_D": 30.0, "C_D_err": 1.5, "t_average_start": 100.0,
               "tau_p": 4.0, "map_samples": 120, "dV_over_V": 0.21, "stuck": 0})
    ds["flow_u"].attrs = {"long_name": "<u> / V_p", "units": "1"}
    ds.to_netcdf(path)
    return ds


def test_keep_maps_keeps_the_maps_to_four_digits_and_the_attributes(tmp_path):
    src = _analysis(tmp_path / "analysis.nc")
    dest = tmp_path / "maps" / "fpd_L32.nc"
    archive.keep_maps(tmp_path / "analysis.nc", dest)
    with xr.open_dataset(dest) as ds:
        assert set(ds.data_vars) == {"flow_u", "flow_v", "flow_dv", "relative_density", "G_p",
                                     "V_series"}
        assert ds["V_series"].dtype == np.float32
        assert np.allclose(ds["V_series"], src["V_series"], rtol=1e-3)
        assert np.array_equal(ds["t_series"], src["t_series"])  # coordinates untouched
        assert ds["flow_u"].dtype == np.float32
        assert ds["flow_u"].attrs["long_name"] == "<u> / V_p"
        assert ds.attrs["C_D"] == 30.0 and "archive" in ds.attrs["comment"]
        for v in ("flow_u", "flow_v", "G_p", "relative_density"):
            a, b = ds[v].values, src[v].values
            scale = np.abs(b).max()
            # 4 significant digits of each value; bit grooming keeps at least that
            assert np.allclose(a, b, rtol=1e-3, atol=1e-6 * scale), v
            assert not np.array_equal(a, b.astype(np.float32)), v  # quantized


def test_figures_draw(tmp_path):
    """The mean-flow, density/G_p and trace figures from kept files."""
    mod = _script()
    _analysis(tmp_path / "analysis.nc")
    for name in ("fpd_a", "rd_b"):
        archive.keep_maps(tmp_path / "analysis.nc", tmp_path / f"{name}.nc")
    mod.flow_figure(tmp_path / "fpd_a.nc", tmp_path / "f.png", extent=3.0)
    mod.density_figure(tmp_path / "fpd_a.nc", tmp_path / "d.png", extent=3.0)
    mod.trace_figure([tmp_path / "fpd_a.nc", tmp_path / "rd_b.nc"], tmp_path / "t.png")
    for png in ("f", "d", "t"):
        assert (tmp_path / f"{png}.png").stat().st_size > 10000, png


def test_shell_summary_reads_fore_aft_contrast(tmp_path):
    _analysis(tmp_path / "analysis.nc")
    (tmp_path / "maps").mkdir()
    archive.keep_maps(tmp_path / "analysis.nc", tmp_path / "maps" / "fpd_a.nc")
    s = archive.shell_summary(tmp_path / "maps" / "fpd_a.nc")
    # relative_density = 1 + 0.01 x (x in lattice units, a_p = 4): the shell
    # 1.6-2.4 a_p holds x of about +-8 in front and behind, 0 beside
    assert s["density_front"] > s["density_side"] > s["density_back"]
    assert abs(s["density_side"] - 1.0) < 0.005
    assert abs((s["density_front"] - 1.0) + (s["density_back"] - 1.0)) < 1e-3  # symmetric
    assert s["C_D"] == 30.0 and s["dV_over_V"] == 0.21 and s["C_D_ratio"] is None
    dest = archive.write_summary(tmp_path / "maps")
    assert dest.read_text().splitlines()[0].split(",") == list(archive.SUMMARY_COLUMNS)


def test_ring_profile_averages_a_radial_flow_over_each_ring(tmp_path):
    """A mean flow of speed r / a_p pointing outward, and delta v = 0.3: each ring of
    RINGS inside the map reads the area-weighted mean radius of its annulus,
    (2/3)(hi^3 - lo^3)/(hi^2 - lo^2), within the binning; a ring starting at the
    map's edge reads None (its corner bins are not a ring)."""
    ds = _analysis(tmp_path / "analysis.nc", n=64)  # a_p = 4: the map reaches 8 a_p
    X, Y = np.meshgrid(ds["x_rel"].values, ds["y_rel"].values)
    ds["flow_u"] = (("y_rel", "x_rel"), X / 4.0)
    ds["flow_v"] = (("y_rel", "x_rel"), Y / 4.0)
    ds.to_netcdf(tmp_path / "radial.nc")
    (tmp_path / "maps").mkdir()
    archive.keep_maps(tmp_path / "radial.nc", tmp_path / "maps" / "fpd_r.nc")
    s = archive.shell_summary(tmp_path / "maps" / "fpd_r.nc")
    for lo, hi in ((2, 4), (4, 8)):
        want = 2.0 / 3.0 * (hi ** 3 - lo ** 3) / (hi ** 2 - lo ** 2)
        assert s[f"speed_r{lo}_{hi}"] == pytest.approx(want, rel=0.01), (lo, hi)
        assert s[f"dv_r{lo}_{hi}"] == pytest.approx(0.3, rel=1e-3)
    assert s["speed_r8_16"] is None and s["dv_r8_16"] is None
    assert s["speed_far_over_near"] is None  # the outer ring is off the map
    row = archive.write_summary(tmp_path / "maps").read_text().splitlines()[1].split(",")
    assert row[list(archive.SUMMARY_COLUMNS).index("speed_r8_16")] == ""


def test_archive_name_carries_every_parameter_of_the_run():
    assert archive.archive_name("fpd", 256, 0.65, 1.5, 2) == "fpd_L256_phi0.650_F1.5_seed2"
    assert archive.archive_name("rd", 128, 0.6999, 0.5, 1) == "rd_L128_phi0.700_F0.5_seed1"


def test_trace_figure_of_archived_runs_only(tmp_path, capsys):
    """``--archived NC ... --traces NAME`` draws the traces of runs kept earlier with
    no sweep to analyse, leaving their own figures alone unless ``--redraw`` asks for
    them; it leaves maps_summary.csv alone and names a missing or misnamed file, or an
    option that draws nothing, in its error."""
    mod = _script()
    _analysis(tmp_path / "analysis.nc")
    maps = tmp_path / "data" / "maps"
    names = ("fpd_L32_phi0.650_F0.5_seed1", "rd_L32_phi0.700_F1.5_seed2")
    for name in names:
        archive.keep_maps(tmp_path / "analysis.nc", maps / f"{name}.nc")
    argv = ["--data", str(tmp_path / "data"), "--docs", str(tmp_path / "figs"),
            "--traces", "tr", "--archived", *(str(maps / f"{n}.nc") for n in names)]
    assert mod.main(argv) == 0
    figs = tmp_path / "figs"
    assert sorted(p.name for p in figs.iterdir()) == ["tr.png"]
    assert mod.main(argv + ["--redraw"]) == 0
    assert sorted(p.name for p in figs.iterdir()) == sorted(
        ["tr.png", f"mean_flow_{names[0]}.png", f"density_{names[0]}.png",
         f"density_{names[1]}.png"])  # the mean flow is drawn for FPD runs only
    assert (figs / "tr.png").stat().st_size > 10000
    assert not (maps / "maps_summary.csv").exists()
    # the traces' shapes beside them: V = 1 + 0.3 sin(n / 7) every 2.5 tau is a sine
    # in t / tau_p (period 17.5 pi / 2 tau_p), whose rate of change is symmetric
    # (skewness 0) and peaks at (2 pi / period) / (1 / sqrt 2) = sqrt(2) * 4 / 17.5
    # times the rms of V
    import csv

    rows = list(csv.DictReader(open(maps / "tr.csv")))
    assert [r["file"] for r in rows] == [f"{n}.nc" for n in names]
    assert set(rows[0]) == set(mod.TRACE_COLUMNS)
    for r in rows:
        assert abs(float(r["dVdt_skewness"])) < 0.05
        assert float(r["dVdt_max_over_dV"]) == pytest.approx(np.sqrt(2) * 4 / 17.5, rel=0.01)
        assert float(r["window_tau_p"]) == pytest.approx((2.5 * 399 + 1.25 - 100) / 4, rel=1e-3)
    with pytest.raises(SystemExit) as e:
        mod.main(["--traces", "tr", "--archived", str(maps / "nope.nc")])
    assert e.value.code == 2 and "nope.nc" in capsys.readouterr().err
    archive.keep_maps(tmp_path / "analysis.nc", maps / "other.nc")
    with pytest.raises(SystemExit) as e:
        mod.main(["--traces", "tr", "--archived", str(maps / "other.nc")])
    assert e.value.code == 2 and "archive_name" in capsys.readouterr().err
    for bad, word in ((["--archived", str(maps / f"{names[0]}.nc")], "--redraw"),
                      ([str(tmp_path / "sweep"), "--redraw"], "give --archived")):
        with pytest.raises(SystemExit) as e:
            mod.main(bad)
        assert e.value.code == 2 and word in capsys.readouterr().err, bad
    with pytest.raises(SystemExit) as e:
        mod.main([])
    assert e.value.code == 2


def test_trace_shape_of_a_saw_tooth_and_a_sine():
    """trace_shape: a saw-tooth that rises for 0.9 of each period and falls in 0.1 has
    a rate of change of two values, whose skewness is (1 - 2 p) / sqrt(p (1 - p)) =
    -8/3 at p = 0.9, and the largest rate 10 over the rms 1/sqrt(12) of a uniform
    ramp; a sine gives 0 and 2 pi A / P over A / sqrt(2)."""
    from fpd_fv.analysis.stats import trace_shape

    s = np.linspace(0.0, 200.0, 200001)
    ph = s % 1.0
    g, m = trace_shape(s, np.where(ph < 0.9, ph / 0.9, (1.0 - ph) / 0.1))
    assert g == pytest.approx(-8.0 / 3.0, rel=2e-3)
    assert m == pytest.approx(10.0 * np.sqrt(12.0), rel=2e-3)
    g, m = trace_shape(s, 1.0 + 0.3 * np.sin(2 * np.pi * s / 3.0))
    assert abs(g) < 0.01 and m == pytest.approx(2 * np.pi / 3.0 * np.sqrt(2), rel=1e-3)
    assert all(np.isnan(trace_shape(s[:2], s[:2])))


def test_parse_archive_name_inverts_archive_name():
    for params in (("fpd", 256, 0.65, 1.5, 2), ("rd", 128, 0.7, 0.5, 1),
                   ("fpd", 64, 0.1, 0.01, 3)):
        assert archive.parse_archive_name(archive.archive_name(*params)) == params
    assert archive.parse_archive_name("other") is None
    assert archive.parse_archive_name("fpd_L256_phi0.650_F0.5") is None  # no seed


def test_seed_means_combine_the_seeds_of_one_point_with_seed_to_seed_errors(tmp_path):
    """maps_seed_means.csv: the kept runs grouped by (method, L, phi, F); the mean and
    std/sqrt(n) over the seeds of each quantity, no error for a lone seed, and files
    not named by archive_name left out."""
    ds = _analysis(tmp_path / "analysis.nc")
    maps = tmp_path / "maps"
    for seed, dv in ((1, 0.2), (2, 0.3), (3, 0.4)):
        ds.attrs["dV_over_V"] = dv
        ds.to_netcdf(tmp_path / f"a{seed}.nc")
        archive.keep_maps(tmp_path / f"a{seed}.nc", maps / f"fpd_L32_phi0.650_F0.5_seed{seed}.nc")
    archive.keep_maps(tmp_path / "a1.nc", maps / "fpd_L32_phi0.700_F0.5_seed2.nc")
    archive.keep_maps(tmp_path / "a1.nc", maps / "notes.nc")
    archive.write_summary(maps)
    import csv
    with open(maps / "maps_seed_means.csv") as fh:
        rows = list(csv.DictReader(fh))
    assert [(r["phi"], r["n_seeds"], r["seeds"]) for r in rows] == [
        ("0.65", "3", "1 2 3"), ("0.7", "1", "2")]
    three, one = rows
    assert float(three["dV_over_V"]) == pytest.approx(0.3)
    assert float(three["dV_over_V_err"]) == pytest.approx(0.1 / np.sqrt(3), rel=1e-5)
    assert float(three["speed_r2_4_err"]) == 0.0  # the same map three times
    assert float(one["dV_over_V"]) == pytest.approx(0.2) and one["dV_over_V_err"] == ""
    assert list(rows[0]) == list(archive.SEED_MEAN_COLUMNS)
    _script().ring_figure(maps / "maps_seed_means.csv", tmp_path / "rings.png", F=0.5)
    assert (tmp_path / "rings.png").stat().st_size > 10000


def test_the_profile_shape_is_the_outer_ring_over_the_inner_one(tmp_path):
    """speed_far_over_near of a radial flow of speed r / a_p on a map reaching 20 a_p:
    the ratio of the rings' area-weighted mean radii, 8-16 over 2-4 a_p, = 4; scaling
    the flow (any normalisation by one velocity) leaves it alone."""
    ds = _analysis(tmp_path / "analysis.nc", n=160)
    X, Y = np.meshgrid(ds["x_rel"].values, ds["y_rel"].values)
    (tmp_path / "maps").mkdir()
    for k, scale in enumerate((1.0, 3.0)):
        ds["flow_u"] = (("y_rel", "x_rel"), scale * X / 4.0)
        ds["flow_v"] = (("y_rel", "x_rel"), scale * Y / 4.0)
        ds.to_netcdf(tmp_path / f"radial{k}.nc")
        archive.keep_maps(tmp_path / f"radial{k}.nc", tmp_path / "maps" / f"fpd_{k}.nc")
        s = archive.shell_summary(tmp_path / "maps" / f"fpd_{k}.nc")
        assert s["speed_far_over_near"] == pytest.approx(4.0, rel=0.01), scale
