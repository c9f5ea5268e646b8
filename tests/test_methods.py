"""The method interface (fpd_fv.methods.base) and its registry: every method keeps the
contract, and a new method runs through the run loop, the output and the summary with
nothing but its class and a registry line."""
import dataclasses
import json
import math

import numpy as np
import pytest
import xarray as xr

from fpd_fv import config
from fpd_fv.friction import DragTable
from fpd_fv.methods import METHODS, REGISTRY, get_method
from fpd_fv.methods.base import Method, StepInfo
from fpd_fv.simulation import run_case


def test_registry_is_the_one_list_of_method_names():
    assert config.METHODS == METHODS == tuple(REGISTRY)
    for name in METHODS:
        cls = get_method(name)
        assert issubclass(cls, Method) and cls.name == name
    with pytest.raises(KeyError):
        get_method("nope")


@pytest.mark.parametrize("name", METHODS)
def test_each_method_keeps_the_contract(name):
    c = config.Case.from_dict({"method": name, "system": {"L": 32, "probe": "B"},
                               "run": {"t_end": 1.0}})
    cls = get_method(name)
    cls.check_case(c, DragTable())  # a case it can run: no CaseError
    m = cls(c, [[16.0, 16.0]], [c.a_probe])
    assert m.t == 0.0 and m.nstep == 0 and m.pos.shape == (1, 2) and m.vel.shape == (1, 2)
    assert m.F_eff == pytest.approx(m.Omega0p / m.Omega0 * m.F)
    assert math.isfinite(m.max_dt(0.5, 0.1)) or m.max_dt(0.5, 0.1) == math.inf
    info = m.step(0.05)
    assert isinstance(info, StepInfo) and m.nstep == 1 and info.t == m.t == 0.05
    state = m.state_dict()
    assert {"t", "nstep", "pos", "vel"} <= set(state)
    if m.has_fields:
        assert set(m.fields()) == {"u", "v", "p", "sumphi_c", "eta_c", "eta_n"}
        assert set(m.mean_fields()) == {"u", "v", "eta_c", "eta_n", "sumphi_c"}
    else:
        assert m.mean_fields() == {}
    entries = m.summary_entries(10.0, {"x": 1})
    assert {"C_D1", "C_D1_source", "C_D_ratio"} <= set(entries)


class Towed(Method):
    """A probe towed at a fixed velocity V = F_eff / C through nothing: the smallest
    method, here to show that the run loop asks a method only through the base."""

    name = "towed"
    C = 20.0

    def __init__(self, case, pos, radius, interactions=None, table=None):
        self.L, self.F = case.system.L, case.drive.F
        self.pos = np.array(pos, dtype=np.float64).reshape(-1, 2)
        self.radius = np.asarray(radius, dtype=np.float64)
        self.N = len(self.radius)
        self.vel = np.zeros_like(self.pos)
        self.interactions = interactions
        self.t, self.nstep = 0.0, 0
        self.Omega0, self.Omega0p = 1.0, 1.0
        self.F_eff = self.F

    def max_dt(self, cfl, max_disp):
        return math.inf

    def step(self, dt):
        self.vel[0, 0] = self.F_eff / self.C
        self.pos += dt * self.vel
        self.t += dt
        self.nstep += 1
        return StepInfo(self.t, dt, self.pos[0, 0], self.pos[0, 1], self.vel[0, 0], 0.0,
                        0.0, 0.0, 0.0, 0.0, 0, "towed")

    def state_dict(self):
        return {"t": self.t, "nstep": self.nstep, "pos": self.pos, "vel": self.vel}

    def load_state_dict(self, d):
        self.t, self.nstep = float(d["t"]), int(d["nstep"])
        self.pos[...], self.vel[...] = d["pos"], d["vel"]

    def reference_drag(self):
        return self.C, "towed at a fixed velocity"


def test_a_new_method_needs_only_its_class_and_a_registry_line(tmp_path, monkeypatch):
    monkeypatch.setitem(REGISTRY, "towed", f"{__name__}:Towed")
    base = config.Case.from_dict({"system": {"L": 32, "probe": "B"},
                                  "run": {"t_end": 200.0}})
    case = dataclasses.replace(base, method="towed")
    s = run_case(case, tmp_path)
    assert s["method"] == "towed" and s["C_D"] == pytest.approx(Towed.C, rel=1e-9)
    assert s["C_D1"] == Towed.C and s["C_D_ratio"] == pytest.approx(1.0)
    assert s["solver_steps"] == {"towed": s["steps"]} and s["dt_max"] == 4.0
    assert not (tmp_path / "fields.nc").exists()  # no lattice fields
    with xr.open_dataset(tmp_path / "probe.nc") as ds:
        assert ds.attrs["method"] == "towed"
        assert float(ds["vx"][-1]) == pytest.approx(base.drive.F / Towed.C)
    with xr.open_dataset(tmp_path / "means.nc") as ds:
        assert json.loads(ds.attrs["case"])["method"]["name"] == "towed"
