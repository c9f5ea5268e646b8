"""The method interface (fpd_fv.methods.base) and its registry: every method keeps the
contract, and a third method registered by a test (its class and its spec, no other
file touched) runs through the schema, the run loop, the output and a sweep."""
import dataclasses
import json
import math

import numpy as np
import pytest
import xarray as xr

from fpd_fv import config
from fpd_fv.friction import DragTable
from fpd_fv.config.key import _Key
from fpd_fv.methods import METHODS, REGISTRY, MethodSpec, get_method, register, unregister
from fpd_fv.methods.base import Method, StepInfo
from fpd_fv.simulation import run_case


def test_registry_is_the_one_list_of_method_names():
    assert config.METHODS == METHODS == tuple(REGISTRY)
    assert all(isinstance(spec, MethodSpec) for spec in REGISTRY.values())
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


@dataclasses.dataclass(frozen=True)
class TowedParams:
    """The third method's own section: its drag coefficient C."""

    C: float


def _towed_resolve(chk, raw, method, values, options):
    """Its own rule and its own default: C below 1e4; dt_max 8 unless given."""
    if method != "towed":
        return
    if values["towed"]["C"] >= 1e4:
        raise chk.fail(f"[towed] C = {values['towed']['C']}: ", "must be < 10000")
    if "dt_max" not in (raw.get("run") or {}):
        values["run"]["dt_max"] = 8.0


class Towed(Method):
    """A probe towed at a fixed velocity V = F_eff / C through nothing: the smallest
    method, here to show that the run loop asks a method only through the base."""

    name = "towed"

    def __init__(self, case, pos, radius, interactions=None, table=None):
        self.L = case.system.L
        self.C = case.towed.C
        self.pos = np.array(pos, dtype=np.float64).reshape(-1, 2)
        self.radius = np.asarray(radius, dtype=np.float64)
        self.N = len(self.radius)
        self.vel = np.zeros_like(self.pos)
        self.interactions = interactions
        self.t, self.nstep = 0.0, 0
        self._init_drive(case, self.radius[0], case.fluid.xi)

    def max_dt(self, cfl, max_disp):
        return math.inf

    def step(self, dt):
        self.vel[0, 0] = self.F_eff / self.C
        self.pos += dt * self.vel
        self.t += dt
        self.nstep += 1
        return StepInfo(self.t, dt, self.pos[0, 0], self.pos[0, 1], self.vel[0, 0], 0.0,
                        0.0, 0.0, 0.0, 0.0, 0, "towed", self.F, 0.0)

    def state_dict(self):
        return {"t": self.t, "nstep": self.nstep, "pos": self.pos, "vel": self.vel}

    def load_state_dict(self, d):
        self.t, self.nstep = float(d["t"]), int(d["nstep"])
        self.pos[...], self.vel[...] = d["pos"], d["vel"]

    def reference_drag(self):
        return self.C, "towed at a fixed velocity"


TOWED = MethodSpec(
    name="towed", target=Towed,
    sections={"towed": (TowedParams, (_Key("C", "float", 20.0, lo=0.0, lo_open=True),))},
    resolve=_towed_resolve, bytes_per_site=8.0, cost_per_site=0.01, drag_guess=None)


@pytest.fixture
def towed():
    register(TOWED)
    try:
        yield TOWED
    finally:
        unregister("towed")
    assert "towed" not in REGISTRY


def test_a_third_method_runs_through_config_loop_output_and_sweep(tmp_path, towed):
    """Registered by this test alone (no other file touched): its section and its rules
    are part of the schema, the loop runs it, the output records it, a sweep runs and
    collects it, and the other methods' cases keep their fingerprints."""
    from fpd_fv import run_sweep
    from fpd_fv.profile import shape_factors
    from fpd_fv.checkpoint import fingerprint

    assert "towed" in config.METHODS and "towed" in config.sections()
    with pytest.raises(config.CaseError, match=r"\[towed\] C = 20000.0: must be < 10000"):
        config.Case.from_dict({"method": "towed", "towed": {"C": 2e4}})
    with pytest.raises(config.CaseError, match=r"\[towed\] C = -1: must be a finite number > 0"):
        config.Case.from_dict({"method": "towed", "towed": {"C": -1}})
    case = config.Case.from_dict({"method": "towed", "system": {"L": 32, "probe": "B"},
                                  "run": {"t_end": 200.0}, "towed": {"C": 25.0}})
    assert case.towed.C == 25.0 and case.run.dt_max == 8.0  # its own default
    assert config.Case.from_dict(case.to_dict()) == case
    s = run_case(case, tmp_path / "run")
    assert s["method"] == "towed" and s["C_D"] == pytest.approx(25.0, rel=1e-9)
    assert s["C_D1"] == 25.0 and s["C_D_ratio"] == pytest.approx(1.0)
    assert s["solver_steps"] == {"towed": s["steps"]} and s["dt_max"] == 8.0
    assert not (tmp_path / "run" / "fields.nc").exists()  # no lattice fields
    with xr.open_dataset(tmp_path / "run" / "probe.nc") as ds:
        assert ds.attrs["method"] == "towed"
        om, om2 = shape_factors(case.a_probe, case.fluid.xi)
        assert float(ds["vx"][-1]) == pytest.approx(om2 / om * case.drive.F / 25.0)
    with xr.open_dataset(tmp_path / "run" / "means.nc") as ds:
        assert json.loads(ds.attrs["case"])["towed"] == {"C": 25.0}

    # a sweep over C, in this process (the registration is this process's)
    from distributed import Client

    with Client(processes=False, n_workers=1, threads_per_worker=1,
                dashboard_address=":0") as client:
        ds = run_sweep(case, grid={"towed.C": [10.0, 40.0]}, directory=tmp_path / "sw",
                           client=client)
    assert ds.C_D.values.tolist() == pytest.approx([10.0, 40.0], rel=1e-9)

    # the shipped methods' cases are untouched by the registration
    fpd = config.Case.from_dict({"system": {"phi": 0.5}})
    before = fingerprint(fpd)
    unregister("towed")
    try:
        assert fingerprint(config.Case.from_dict({"system": {"phi": 0.5}})) == before
    finally:
        register(TOWED)


def test_the_shipped_fingerprints_are_pinned():
    """Checkpoints written before the method specs (fpd_fv 0.1.0.dev0, session 16) keep
    resuming: the fingerprints of three cases, as that version computed them."""
    from fpd_fv.checkpoint import fingerprint

    pinned = {"fpd": ({}, "ec0f49025dfd446b", "1284cee767f56dee"),
              "fpd-dense": ({"system": {"phi": 0.5}}, "a7cccbc0f1c31c55", "e58b98861fec72e6"),
              "rd-dense": ({"method": "rd", "system": {"phi": 0.6}}, "dacd820f0fbe26de",
                           "404ea6df0bfc829c")}
    for name, (d, now, legacy) in pinned.items():
        c = config.Case.from_dict(d)
        assert (fingerprint(c), fingerprint(c, legacy=True)) == (now, legacy), name


def test_a_method_cannot_take_names_the_schema_uses():
    """register() refuses a method whose section or option another method, the shared
    schema or a case attribute already owns (one schema holds them all)."""
    for bad in (MethodSpec("clash1", Towed, sections={"run": (TowedParams, ())}),
                MethodSpec("clash2", Towed, sections={"solver": (TowedParams, ())}),
                MethodSpec("clash3", Towed, options=(_Key("scheme", "choice", "a",
                                                          choices=("a",)),)),
                MethodSpec("clash4", Towed, sections={"params": (TowedParams, ())})):
        with pytest.raises(ValueError, match="are taken"):
            register(bad)
        assert bad.name not in REGISTRY
    with pytest.raises(ValueError, match="registered already"):
        register(MethodSpec("fpd", Towed))
    assert config.Case.from_dict({}).run.t_end == 1500.0  # the schema is untouched


def test_a_case_is_hashable_and_pickles():
    import copy
    import pickle

    a = config.Case.from_dict({"method": "rd", "rd": {"zeta_A": 3.0}})
    b = config.Case.from_dict({"method": "rd", "rd": {"zeta_A": 3.0}})
    assert a == b and hash(a) == hash(b) and len({a, b}) == 1
    assert pickle.loads(pickle.dumps(a)) == a == copy.deepcopy(a)
    assert a.rd.zeta_A == 3.0 and a.scheme == "implicit"
    with pytest.raises(AttributeError, match="no attribute 'nope'"):
        a.nope


def test_a_cases_tables_are_read_only_and_replace_makes_the_variant():
    import pickle

    raw = {"method": "rd", "rd": {"zeta_A": 3.0}, "drive": {"F": 0.5}}
    a = config.Case.from_dict(raw)
    h = hash(a)
    for table, key in ((a.options, "scheme"), (a.params, "rd"),
                       (a.source_dict, "drive"), (a.source_dict["drive"], "F")):
        with pytest.raises(TypeError, match="read-only.*case.replace"):
            table[key] = 1.0
        with pytest.raises(TypeError, match="read-only"):
            del table[key]
    raw["drive"]["F"] = 9.0  # the author's dict changes after the build: not the case
    assert a.source_dict["drive"]["F"] == 0.5 and hash(a) == h
    assert a.options == dict(a.options) and a.options["scheme"] == a.scheme == "implicit"
    b = a.replace({"drive.F": 0.2, "rd.zeta_A": 4.0})
    assert (b.drive.F, b.rd.zeta_A, a.drive.F, a.rd.zeta_A) == (0.2, 4.0, 0.5, 3.0)
    assert hash(a) == h and pickle.loads(pickle.dumps(a.source_dict)) == a.source_dict
