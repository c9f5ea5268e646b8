"""The schema: every key of every section with its type, default and range
(:class:`_Key`), the shared sections :data:`_COMMON_SECTIONS`, and the whole schema of
the registered methods: :func:`sections`, :func:`method_keys`, :func:`top_keys` (each
method's own keys come from its :class:`fpd_fv.methods.spec.MethodSpec`)."""
from __future__ import annotations

from .key import _BOUNDED, _POS, _TIME, MAX_STEPS, MIN_TIME, SHARED_SECTIONS, _Key  # noqa: F401
from .sections import (DRIVE_MODES, TRANSVERSE, WINDOW_RULES, Drive, Fluid, Output,
                       Potential, Run, System)

#: the sections every method reads; each method's own come from its spec
_COMMON_SECTIONS: dict[str, tuple[type, tuple[_Key, ...]]] = {
    "system": (System, (
        _Key("L", "int", 64, lo=16),
        _Key("phi", "float", 0.0, lo=0.0, hi=0.80),
        _Key("probe", "choice", "A", choices=("A", "B")),
        _Key("seed", "int", 1, lo=0),
        _Key("a_A", "float", 8.96, **_POS),
        _Key("a_B", "float", 6.4, **_POS),
    )),
    "drive": (Drive, (
        _Key("F", "float", 0.5, lo=0.0),
        _Key("mode", "choice", "force", choices=DRIVE_MODES),
        _Key("V", "float", None, optional=True, **_POS),
        _Key("transverse", "choice", "free", choices=TRANSVERSE),
        _Key("F0", "float", 0.0, lo=0.0),
        _Key("F1", "float", None, optional=True, **_POS),
        _Key("omega", "float", None, optional=True, lo=0.0, lo_open=True, hi=1e6),
        _Key("V0", "float", 0.0, lo=0.0),
        _Key("V1", "float", None, optional=True, **_POS),
    )),
    "fluid": (Fluid, (
        _Key("rho", "float", 1.0, **_BOUNDED),
        _Key("eta_s", "float", 1.0, **_BOUNDED),
        _Key("eta_p", "float", 50.0, **_BOUNDED),
        _Key("xi", "float", 1.0, **_POS),
    )),
    "potential": (Potential, (
        _Key("epsilon", "float", 1.0, **_BOUNDED),
        _Key("cutoff", "float", 1.5, lo=1.0, lo_open=True),
    )),
    "run": (Run, (
        _Key("t_end", "float", 1500.0, **_TIME),
        _Key("dt", "float", None, optional=True, **_TIME),
        _Key("dt_init", "float", 0.05, **_TIME),
        _Key("dt_max", "float", 4.0, **_TIME),
        _Key("cfl", "float", 0.5, lo=0.0, lo_open=True, hi=1.0),
        _Key("max_disp", "float", 0.1, **_POS),
        _Key("dt_growth", "float", 1.1, lo=1.0, lo_open=True),
        _Key("transient", "float", 0.3, lo=0.0, hi=1.0, hi_open=True),
        _Key("progress_every", "float", 2.0, **_POS),
        _Key("log_every", "int", 50, lo=1),
        _Key("stuck_travel", "float", 0.01, lo=0.0),
        _Key("window", "choice", "travel", choices=WINDOW_RULES),
        _Key("window_travel", "float", 1.0, lo=0.0, hi=1e3),
        _Key("flow_travel", "float", 2.0, lo=0.0, lo_open=True, hi=1e6),
        _Key("arrest_travel", "float", 0.1, lo=0.0, lo_open=True, hi=1e6),
    )),
    "output": (Output, (
        _Key("probe_every", "int", 1, lo=1),
        _Key("particles_every", "float", 10.0, lo=0.0),
        _Key("fields_every", "float", 250.0, lo=0.0),
        _Key("means_every", "float", 5.0, **_POS),
        _Key("checkpoint_every", "float", 300.0, **_POS),
    )),
}


assert tuple(_COMMON_SECTIONS) == SHARED_SECTIONS


def _specs():
    from ..methods import specs

    return specs()


def sections() -> dict[str, tuple[type, tuple[_Key, ...]]]:
    """Every section of the schema: the shared ones, then each registered method's."""
    out = dict(_COMMON_SECTIONS)
    for spec in _specs():
        out.update(spec.sections)
    return out


def method_keys() -> tuple[_Key, ...]:
    """The keys of the [method] table: ``name`` (the registered methods), then each
    method's own options."""
    from ..methods import DEFAULT_METHOD

    specs = _specs()
    keys = [_Key("name", "choice", DEFAULT_METHOD, choices=tuple(s.name for s in specs))]
    for spec in specs:
        keys.extend(spec.options)
    return tuple(keys)


def top_keys() -> tuple[str, ...]:
    """The keys of a case's top level: ``method`` and the sections."""
    return ("method",) + tuple(sections())


def __getattr__(name):
    # the schema as it stands now (a method registered later adds its keys)
    if name == "_SECTIONS":
        return sections()
    if name == "_TOP_KEYS":
        return top_keys()
    if name == "_METHOD_KEYS":
        return method_keys()
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


