"""RunOutput writers: round trip, resume at checkpoint counts, CF/SGRID compliance.

Synthetic data only (no solver run): random but plausible arrays from fixed seeds.
"""
import json

import numpy as np
import pytest
import xarray as xr

from fpd_fv.output import FILES, ProbeFrameMeans, RunOutput

L, N = 16, 5
RADIUS = np.array([8.96, 6.4, 8.96, 6.4, 6.4]) / 4  # small disks for a small box
SPECIES = np.array([0, 1, 0, 1, 1], dtype=np.int8)
CASE = {"fluid": {"eta_s": 1.0, "eta_p": 50.0, "rho": 1.0, "xi": 1.0},
        "drive": {"F": 0.5}, "system": {"L": L}, "method": {"name": "fpd"}}


def _steps(n_steps=60, seed=3):
    """A deterministic record stream: (kind, args) per call of the run loop."""
    rng = np.random.default_rng(seed)
    pos = rng.uniform(0, L, (N, 2))
    t = 0.0
    out = []
    for k in range(n_steps):
        dt = 0.1 + 0.05 * rng.uniform()
        t += dt
        vel = 0.01 * rng.normal(size=(N, 2))
        pos = pos + dt * vel + np.array([0.3, 0.0])  # crosses the box: unwrapped > L
        out.append(("probe", (t, dt, pos[0, 0], pos[0, 1], vel[0, 0], vel[0, 1],
                              -0.4 + 0.01 * rng.normal(), 0.01 * rng.normal(),
                              -0.04, 0.001)))
        if k % 4 == 3:
            st = rng.uniform(0.5, 2.0, N)
            out.append(("particles", (t, pos.copy(), vel, st)))
            u, v = 0.01 * rng.normal(size=(2, L, L))
            phi = rng.uniform(0, 1, (L, L))
            eta_c = 1 + 49 * phi
            eta_n = 1 + 49 * rng.uniform(0, 1, (L, L))
            out.append(("means", (t, np.mod(pos, L), st, u, v, eta_c, eta_n, phi)))
            if k % 8 == 7:
                out.append(("fields", (t, u, v, rng.normal(size=(L, L)), phi, eta_c, eta_n)))
    return out


def _feed(out, stream):
    for kind, args in stream:
        if kind == "means":
            out.means.add(*args)
        else:
            getattr(out, kind)(*args)


def _new(tmp, start=None, **kw):
    return RunOutput(tmp, CASE, "fpd", L, RADIUS, SPECIES, 0.44, {"seed": 7}, start=start,
                     n_bins=8, probe_chunk=16, fields=True, **kw)


def test_round_trip(tmp_path):
    stream = _steps()
    with _new(tmp_path) as out:
        _feed(out, stream)
    probe = [a for k, a in stream if k == "probe"]
    parts = [a for k, a in stream if k == "particles"]
    flds = [a for k, a in stream if k == "fields"]
    with xr.open_dataset(tmp_path / FILES["probe"]) as ds:
        arr = np.array(probe)
        for c, name in enumerate(("t", "dt", "x", "y", "vx", "vy", "fluid_fx", "fluid_fy",
                                  "solid_fx", "solid_fy")):
            np.testing.assert_array_equal(ds[name].values, arr[:, c])
        assert ds["t"].dtype == np.float64 and np.all(np.diff(ds["t"].values) > 0)
        assert json.loads(ds.attrs["case"]) == CASE
        assert ds.attrs["Conventions"] == "CF-1.11"
        assert ds["t"].attrs["units"] == "1" and "axis" not in ds["t"].attrs
    with xr.open_dataset(tmp_path / FILES["particles"]) as ds:
        pos = np.array([a[1] for a in parts])
        np.testing.assert_array_equal(ds["x_unwrapped"].values, pos[:, :, 0])
        np.testing.assert_array_equal(ds["y_unwrapped"].values, pos[:, :, 1])
        np.testing.assert_array_equal(ds["x"].values, np.mod(pos[:, :, 0], L).astype(np.float32))
        np.testing.assert_array_equal(ds["stress_trace"].values,
                                      np.array([a[3] for a in parts], dtype=np.float32))
        np.testing.assert_array_equal(ds["species"].values, SPECIES)
        np.testing.assert_array_equal(ds["radius"].values, RADIUS)
        assert ds["trajectory"].attrs["cf_role"] == "trajectory_id"
        assert ds.attrs["featureType"] == "trajectory"
        assert pos[:, 0, 0].max() > L  # the unwrapped record really is unwrapped
    with xr.open_dataset(tmp_path / FILES["fields"]) as ds:
        assert ds["u"].dims == ("t", "y_center", "x_node")  # CF order T, Y, X
        assert ds["v"].dims == ("t", "y_node", "x_center")
        assert ds["u"].attrs["location"] == "edge1" and ds["p"].attrs["location"] == "face"
        assert ds["grid"].attrs["cf_role"] == "grid_topology"
        u = np.array([a[1] for a in flds])
        v = np.array([a[2] for a in flds])
        # the solver's [i, j] arrays, read back in (x, y) order by dimension name
        np.testing.assert_array_equal(ds["u"].transpose("t", "x_node", "y_center").values,
                                      u.astype(np.float32))
        # vorticity at nodes: numpy twin of d_x v - d_y u
        w = (v - np.roll(v, 1, axis=1)) - (u - np.roll(u, 1, axis=2))
        np.testing.assert_allclose(ds["vorticity"].transpose("t", "x_node", "y_node").values,
                                   w, rtol=1e-5, atol=1e-7)
        np.testing.assert_allclose(ds["dissipation_total"].values,
                                   ds["dissipation"].values.sum(axis=(1, 2)), rtol=1e-5)
        assert np.all(ds["dissipation_solvent"].values <= ds["dissipation"].values + 1e-7)
    with xr.open_dataset(tmp_path / FILES["means"]) as ds:
        n = sum(1 for k, _ in stream if k == "means")
        assert int(ds["n_samples"]) == n
        assert float(ds["host_count"].sum()) == n * (N - 1)


def _values(path):
    with xr.open_dataset(path) as ds:
        return {k: ds[k].values.copy() for k in ds.variables}


def test_resume_reproduces_uninterrupted_write(tmp_path):
    stream = _steps()
    a, b = tmp_path / "a", tmp_path / "b"
    with _new(a) as out:
        _feed(out, stream)
    cut, crash = 37, 52  # checkpoint after record 37; the crashed run went on to 52
    out = _new(b)
    _feed(out, stream[:cut])
    counts = out.counts()
    _feed(out, stream[cut:crash])
    out.close()  # records and a means.nc beyond the checkpoint reached the disk
    with _new(b, start=counts) as out:
        _feed(out, stream[cut:])
    for name in FILES.values():
        va, vb = _values(a / name), _values(b / name)
        assert va.keys() == vb.keys()
        for k in va:
            np.testing.assert_array_equal(va[k], vb[k], err_msg=f"{name}:{k}")
    with xr.open_dataset(b / FILES["probe"]) as ds:
        assert "resumed at record" in ds.attrs["history"]


def test_time_must_increase(tmp_path):
    with _new(tmp_path) as out:
        out.probe(1.0, 0.1, 0, 0, 0, 0, 0, 0, 0, 0)
        with pytest.raises(ValueError, match="increase strictly"):
            out.probe(1.0, 0.1, 0, 0, 0, 0, 0, 0, 0, 0)


def test_probe_frame_binning_minimum_image():
    m = ProbeFrameMeans(L=16, radius=[1, 1, 1], species=[0, 0, 1], n_bins=16)
    # probe near the right edge, a host just across the boundary (relative +1.5, 0)
    pos = np.array([[15.2, 8.0], [0.7, 8.0], [15.2, 3.5]])
    m.add(0.0, pos, np.array([1.0, 2.0, -1.0]))
    ix = np.argwhere(m.host_count[0] > 0)
    assert ix.tolist() == [[9, 8]]           # bin 9 spans x_rel in [1, 2)
    assert np.argwhere(m.host_count[1] > 0).tolist() == [[8, 3]]  # y_rel = -4.5
    assert m.gp_sum[9, 8] == 2.0 and m.gp_sum[8, 3] == -1.0


def test_flow_map_is_centred_on_the_probe():
    # a velocity blob at one cell centre lands in the map cell whose label x_rel,
    # y_rel is within half a lattice spacing of its true position relative to R_0
    rng = np.random.default_rng(5)
    Lb = 16
    x_rel = np.arange(Lb) - Lb // 2 + 0.5
    for _ in range(20):
        m = ProbeFrameMeans(L=Lb, radius=[1.0], species=[0], n_bins=16)
        i, j = rng.integers(0, Lb, 2)
        u = np.zeros((Lb, Lb))
        u[i, j] = u[(i + 1) % Lb, j] = 1.0  # both x-faces of cell (i, j): centre value 1
        r0 = rng.uniform(0, Lb, 2)
        m.add(0.0, r0[None, :], np.zeros(1), u, np.zeros((Lb, Lb)))
        (a, b), = np.argwhere(m.flow_u_sum == 1.0)
        true = (np.array([i, j]) + 0.5 - r0 + Lb / 2) % Lb - Lb / 2
        assert np.all(np.abs(np.array([x_rel[a], x_rel[b]]) - true) <= 0.5 + 1e-12)


# ------------------------------------------------------------------ CF compliance


def _checker(path, skip=()):
    """(high, medium, messages) of compliance-checker cf:1.11 on ``path``."""
    import warnings

    with warnings.catch_warnings():  # its deprecated ioos_sos plugin warns on import
        warnings.simplefilter("ignore", DeprecationWarning)
        pytest.importorskip("compliance_checker")
        from compliance_checker.runner import CheckSuite, ComplianceChecker

        CheckSuite.load_all_available_checkers()
    report = path.with_suffix(".cc.json")
    ComplianceChecker.run_checker(str(path), ["cf:1.11"], 0, "normal",
                                  skip_checks=list(skip), output_filename=str(report),
                                  output_format=["json_new"])
    r = json.loads(report.read_text())[str(path)]["cf:1.11"]
    msgs = [m for key in ("high_priorities", "medium_priorities")
            for g in r.get(key, []) if g["value"][0] < g["value"][1] for m in g["msgs"]]
    return r["high_count"], r["medium_count"], msgs


@pytest.fixture(scope="module")
def written(tmp_path_factory):
    d = tmp_path_factory.mktemp("cf")
    with _new(d) as out:
        _feed(out, _steps(40))
    rd = d / "rd"
    with RunOutput(rd, CASE, "rd", L, RADIUS, SPECIES, 0.44, n_bins=8) as out:
        _feed(out, [s for s in _steps(40) if s[0] != "fields"
                    and s[0] != "means"])
        out.means.add(1e3, np.random.default_rng(0).uniform(0, L, (N, 2)), np.ones(N))
    return d


@pytest.mark.parametrize("name", ["probe.nc", "particles.nc", "fields.nc", "means.nc",
                                  "rd/particles.nc", "rd/means.nc"])
def test_cf_compliance(written, name):
    # The checker's CF 9.5 test (check_cf_role) knows only the discrete-sampling
    # roles (timeseries_id, profile_id, trajectory_id) and reports the SGRID
    # cf_role = "grid_topology" as invalid; SGRID-0.3 defines it, so that one check
    # is skipped for fields.nc (particles.nc keeps it: its trajectory_id is tested).
    skip = ["check_cf_role"] if name == "fields.nc" else []
    high, medium, msgs = _checker(written / name, skip)
    assert (high, medium) == (0, 0), msgs
