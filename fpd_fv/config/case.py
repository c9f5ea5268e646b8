"""The validated, fully resolved :class:`Case`, :func:`load_case` (a case directory),
and :func:`_build`: a mapping checked key by key against the schema, the rules
between keys, the defaults that depend on other keys."""
from __future__ import annotations

import dataclasses
import math
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Iterator, Mapping

from ..errors import CaseError
from .keys import _COMMON_SECTIONS, MAX_STEPS, MIN_TIME, method_keys, sections, top_keys
from .memory import _check_memory
from .messages import _Checker, _num, _show, _type_name
from .reader import _not_utf8, read_toml
from .sections import (CASE_FILE, STEPS_PER_PERIOD, Drive, Fluid, Output, Potential, Run,
                       System)

# --------------------------------------------------------------------------- tables


class FrozenTable(Mapping):
    """A read-only mapping: a :class:`Case`'s ``options``, ``params`` and
    ``source_dict``.  A frozen case hashes its tables, so they must not change under
    it; ``case.replace(...)`` makes a changed case.  Compares equal to a dict with the
    same items, pickles (a sweep sends cases to its workers) and deep-copies."""

    __slots__ = ("_items",)

    def __init__(self, items: Mapping[str, Any] = ()):
        object.__setattr__(self, "_items", dict(items))

    def __getitem__(self, key: str) -> Any:
        return self._items[key]

    def __iter__(self) -> Iterator[str]:
        return iter(self._items)

    def __len__(self) -> int:
        return len(self._items)

    def __setitem__(self, key, value):
        raise TypeError(f"a case's table is read-only (setting {key!r}): make a variant "
                        f"with case.replace(...)")

    def __delitem__(self, key):
        raise TypeError(f"a case's table is read-only (deleting {key!r}): make a variant "
                        f"with case.replace(...)")

    def __setattr__(self, name, value):
        raise AttributeError(f"{type(self).__name__} is read-only: use case.replace()")

    def __repr__(self) -> str:
        return repr(self._items)

    def __reduce__(self):
        return (type(self), (self._items,))


def freeze(value: Any) -> Any:
    """``value`` with every nested dict made a :class:`FrozenTable` (lists as tuples)."""
    if isinstance(value, Mapping):
        return FrozenTable({k: freeze(v) for k, v in value.items()})
    if isinstance(value, list):
        return tuple(freeze(v) for v in value)
    return value


def thaw(value: Any) -> Any:
    """The plain, mutable copy of a :func:`freeze`-d value (dicts and lists)."""
    if isinstance(value, Mapping):
        return {k: thaw(v) for k, v in value.items()}
    if isinstance(value, tuple):
        return [thaw(v) for v in value]
    return value


# --------------------------------------------------------------------------- Case


@dataclass(frozen=True)
class Case:
    """A fully resolved, validated case.

    ``method`` is the registered method's name (:data:`fpd_fv.methods.REGISTRY`);
    ``system`` ... ``output`` the sections every method reads.  What the methods own
    is resolved too, for every registered method (a sweep's base may carry the keys of
    several): ``options`` the ``[method]`` keys beyond ``name`` by attribute
    (``case.scheme``, ``case.solver_kind``: FPD's momentum step and viscous solver),
    ``params`` the methods' own sections by name (``case.solver``, ``case.rd``); both
    read as attributes.  ``case_dir`` is where the case lives (None for a case built
    from a dict) and takes no part in equality.  The tables are read-only
    (:class:`FrozenTable`): a case hashes them; :meth:`replace` makes a variant.
    """

    method: str
    system: System
    drive: Drive
    fluid: Fluid
    potential: Potential
    run: Run
    output: Output
    options: Mapping[str, Any] = field(default_factory=dict)
    params: Mapping[str, Any] = field(default_factory=dict)
    case_dir: Path | None = field(default=None, compare=False)
    #: the mapping the case was built from (what its author wrote), for :meth:`replace`
    source_dict: Mapping[str, Any] | None = field(default=None, compare=False, repr=False)

    def __post_init__(self):
        for name in ("options", "params"):
            object.__setattr__(self, name, FrozenTable(getattr(self, name)))
        if self.source_dict is not None:
            object.__setattr__(self, "source_dict", freeze(self.source_dict))

    def __hash__(self):  # the methods' tables are dicts: hash their items
        return hash((self.method, self.system, self.drive, self.fluid, self.potential,
                     self.run, self.output, tuple(sorted(self.options.items())),
                     tuple(sorted(self.params.items()))))

    def __getattr__(self, name):
        # only reached for names that are not fields: a method's option or section
        d = self.__dict__
        for table in ("options", "params"):
            if table in d and name in d[table]:
                return d[table][name]
        raise AttributeError(f"{type(self).__name__!r} has no attribute {name!r} (not a "
                             f"section or [method] key of a registered method)")

    @property
    def a_probe(self) -> float:
        """Radius of the probe [lattice units]."""
        return self.system.a_A if self.system.probe == "A" else self.system.a_B

    def to_dict(self) -> dict[str, dict[str, Any]]:
        """The resolved configuration as plain nested dicts (``method`` as a table).

        ``Case.from_dict(case.to_dict())`` gives back an equal case.  An adaptive
        ``run.dt`` is ``None``.
        """
        method: dict[str, Any] = {"name": self.method}
        for key in method_keys()[1:]:
            attr = key.attr or key.name
            if attr in self.options:
                method[key.name] = self.options[attr]
        out: dict[str, dict[str, Any]] = {"method": method}
        for section in sections():
            value = getattr(self, section, None)
            if value is not None:
                out[section] = dataclasses.asdict(value)
        return out

    @classmethod
    def from_dict(cls, d: Mapping[str, Any], case_dir: str | Path | None = None,
                  *, source: str = "<dict>") -> "Case":
        """Validate a case.toml-shaped mapping and fill in defaults.

        ``source`` names the origin in error messages ("case.toml" from
        :func:`load_case`).  Raises :class:`CaseError` on the first problem.
        """
        return _build(d, None if case_dir is None else Path(case_dir), source)

    @classmethod
    def from_toml(cls, path: str | Path) -> "Case":
        """Read and validate a case file (a case.toml anywhere, or a case directory);
        raises :class:`CaseError` with the command line's one-line message."""
        path = Path(path)
        if path.is_dir():
            return load_case(path)
        try:
            if not path.is_file():
                raise CaseError(f"{path}: not found")
        except OSError as err:
            raise CaseError(f"{path}: cannot read ({err.strerror or err})") from None
        raw, _ = read_toml(path, path.name)
        return _build(raw, None, path.name)

    def replace(self, changes: Mapping[str, Any] | None = None, **kw) -> "Case":
        """A variant of this case: ``changes`` maps dotted keys ("drive.F",
        "system.phi", "method") to new values (``kw`` spells the dot as a double
        underscore: ``drive__F=0.2``).  The new case is built from what this one was
        built from plus the changes, and validated as case.toml is, so defaults that
        depend on other keys (the dense dt_max, the window) follow the change."""
        base = thaw(self.source_dict) if self.source_dict is not None else self.to_dict()
        items = dict(changes or {})
        items.update({k.replace("__", "."): v for k, v in kw.items()})
        for key, value in items.items():
            parts = key.split(".")
            if len(parts) == 1:
                if parts[0] != "method":
                    raise CaseError(f"replace: {key!r}: a key is 'section.key' (or "
                                    f"'method')")
                base["method"] = value
                continue
            if len(parts) != 2:
                raise CaseError(f"replace: {key!r}: a key is 'section.key'")
            section, name = parts
            if section == "method" and isinstance(base.get("method"), str):
                base["method"] = {"name": base["method"]}
            table = base.setdefault(section, {})
            if not isinstance(table, dict):
                raise CaseError(f"replace: {key!r}: [{section}] is not a table")
            table[name] = value
        return _build(base, self.case_dir, "<replace>")


def load_case(case_dir: str | Path) -> Case:
    """Read and validate ``CASE_DIR/case.toml``; raises :class:`CaseError`."""
    case_dir = Path(case_dir)
    if not case_dir.exists():
        raise CaseError(f"{case_dir}: no such case directory")
    if not case_dir.is_dir():
        hint = " (pass the directory that holds it)" if case_dir.name == CASE_FILE else ""
        raise CaseError(f"{case_dir}: is a file, not a case directory{hint}; "
                        f"a case directory holds a {CASE_FILE}")
    if _not_utf8(case_dir):
        raise CaseError(f"{os.fsencode(case_dir)!r}: the case directory's name is not "
                        f"valid UTF-8 (output files record it); rename it with UTF-8 "
                        f"characters only")
    path = case_dir / CASE_FILE
    try:
        if not path.exists():
            raise CaseError(f"{path}: not found; a case directory must hold a {CASE_FILE}")
    except OSError as err:  # a case directory we may not look into
        raise CaseError(f"{path}: cannot read ({err.strerror or err})") from None
    raw, _ = read_toml(path, CASE_FILE)
    return _build(raw, case_dir, CASE_FILE)


# --------------------------------------------------------------------------- building


def _build(d: Mapping[str, Any], case_dir: Path | None, source: str) -> Case:
    from ..methods import specs

    schema, tops, mkeys = sections(), top_keys(), method_keys()
    chk = _Checker(source, schema, tops)
    if not isinstance(d, Mapping):
        raise chk.fail("", f"must be a table of settings, not {_type_name(d)}")
    chk.unknown(d, tops, None)

    # method: a bare string, or a [method] table
    m = d.get("method", {})
    if isinstance(m, str):
        method = chk.value(mkeys[0], {"name": m}, "method")
        m = {}
    elif isinstance(m, Mapping):
        chk.unknown(m, tuple(k.name for k in mkeys), "method")
        method = chk.value(mkeys[0], m, "[method] name")
    else:
        names = " or ".join(f'"{c}"' for c in mkeys[0].choices)
        raise chk.fail(f"method = {_show(m)}: ",
                       f"must be {names}, or a [method] table with keys "
                       + ", ".join(k.name for k in mkeys))
    options = {k.attr or k.name: chk.value(k, m, f"[method] {k.name}") for k in mkeys[1:]}

    values: dict[str, dict[str, Any]] = {}
    for section, (_, keys) in schema.items():
        raw = d.get(section, {})
        if not isinstance(raw, Mapping):
            raise chk.fail(f"{section} = {_show(raw)}: ",
                           f"must be a table [{section}] with keys "
                           + ", ".join(k.name for k in keys))
        chk.unknown(raw, tuple(k.name for k in keys), section)
        values[section] = {k.name: chk.value(k, raw, f"[{section}] {k.name}")
                           for k in keys}

    sysv, fluid, run = values["system"], values["fluid"], values["run"]
    _check_drive(chk, d.get("drive") or {}, values["drive"])
    if fluid["eta_p"] < fluid["eta_s"]:
        raise chk.fail(f"[fluid] eta_p = {_show(fluid['eta_p'])}: ",
                       f"must be >= eta_s (= {_num(fluid['eta_s'])})")
    a_name = f"a_{sysv['probe']}"
    a_probe = sysv[a_name]
    need = 2.0 * (a_probe + 4.0 * fluid["xi"])
    if not need < sysv["L"]:
        raise chk.fail(f"[system] L = {sysv['L']}: ",
                       f"must be an integer > 2*({a_name} + 4*xi) = "
                       f"2*({_num(a_probe)} + 4*{_num(fluid['xi'])}) = {_num(need)} "
                       f"so that the probe and its interface fit in the box")
    _check_memory(chk, method, sysv)
    if sysv["phi"] == 0 and "window" not in (d.get("run") or {}):
        # a lone probe's start is the flow developing over the viscous time, not a
        # distance: its window is a cut in time (docs/physics.md §5)
        run["window"] = "time"
    if not run["arrest_travel"] < run["flow_travel"]:
        raise chk.fail(f"[run] arrest_travel = {_show(run['arrest_travel'])}: ",
                       f"must be < flow_travel (= {_num(run['flow_travel'])}): a probe "
                       f"cannot be both stuck and flowing")
    # each method's defaults that depend on other keys, and its rules between keys
    for spec in specs():
        if spec.resolve is not None:
            spec.resolve(chk, d, method, values, options)
    drive = values["drive"]
    if drive["mode"] == "oscillatory":
        least = run["t_end"] * STEPS_PER_PERIOD * drive["omega"] / (2.0 * math.pi)
        if least > MAX_STEPS:
            raise chk.fail(f"[drive] omega = {_show(drive['omega'])}: ",
                           f"needs at least {least:.3g} steps to t_end = "
                           f"{_num(run['t_end'])} ({STEPS_PER_PERIOD} a period), more than "
                           f"{MAX_STEPS:.0e}: lower omega or t_end")
    if drive["mode"] == "oscillatory" and run["dt"] is not None:
        cap = 2.0 * math.pi / drive["omega"] / STEPS_PER_PERIOD
        if run["dt"] > cap * (1.0 + 1e-12):  # T/32 itself, rounded either way, is fine
            raise chk.fail(f"[run] dt = {_show(run['dt'])}: ",
                           f"must be <= 2 pi/(omega {STEPS_PER_PERIOD}) = {_num(cap)} with "
                           f"[drive] omega = {_num(drive['omega'])} (at least "
                           f"{STEPS_PER_PERIOD} steps a period; lower omega or dt)")
    if run["dt_init"] > run["dt_max"]:
        raise chk.fail(f"[run] dt_init = {_show(run['dt_init'])}: ",
                       f"must be <= dt_max (= {_num(run['dt_max'])})")

    for key in ("t_end", "dt", "dt_init", "dt_max"):
        if run[key] is not None and run[key] < MIN_TIME:
            raise chk.fail(f"[run] {key} = {_show(run[key])}: ",
                           f"must be >= {MIN_TIME:g} (a shorter time step divides to "
                           f"infinities)")
    if run["dt"] is not None and run["t_end"] / run["dt"] > MAX_STEPS:
        raise chk.fail(f"[run] dt = {_show(run['dt'])}: ",
                       f"must be >= t_end/{MAX_STEPS:.0e} = {_num(run['t_end'] / MAX_STEPS)} "
                       f"(at most {MAX_STEPS:.0e} steps)")

    return Case(
        method=method,
        **{s: cls(**values[s]) for s, (cls, _) in _COMMON_SECTIONS.items()},
        options=options,
        params={s: cls(**values[s]) for s, (cls, _) in schema.items()
                if s not in _COMMON_SECTIONS},
        case_dir=case_dir, source_dict=d,  # frozen (a deep copy) by Case
    )


def _check_drive(chk: _Checker, raw: Mapping, drive: dict) -> None:
    """The [drive] rules: mode "force" takes F and no V; mode "velocity" takes V and no
    F (its force is measured; the resolved case holds F = 0, which is therefore
    accepted back, so that ``Case.from_dict(case.to_dict())`` round-trips)."""
    F_given = "F" in raw and drive["F"] != 0.0
    if F_given and drive["V"] is not None:
        raise chk.fail(f"[drive] F = {_show(raw['F'])}, V = {_show(raw['V'])}: ",
                       'give one of them: F with mode = "force", or V with mode = '
                       '"velocity" (the force is then measured)')
    # the oscillatory keys given (at their defaults, as to_dict() writes them for any
    # drive, they are not)
    osc = {k: raw[k] for k in ("F0", "F1", "omega", "V0", "V1")
           if k in raw and raw[k] is not None and not (k in ("F0", "V0") and raw[k] == 0)}
    if drive["mode"] == "oscillatory" and drive["V1"] is not None:
        # the oscillating prescribed velocity V0 + V1 sin(omega t), its force measured
        for k in ("F0", "F1"):
            if k in osc:
                raise chk.fail(f"[drive] {k} = {_show(osc[k])}, V1 = {_show(raw['V1'])}: ",
                               "give one of them: F0, F1 for an oscillating force, or "
                               "V0, V1 for an oscillating velocity (its force is measured)")
        if drive["omega"] is None:
            raise chk.fail('[drive] mode = "oscillatory": ',
                           "needs omega (V(t) = V0 + V1 sin(omega t); V1 and omega finite "
                           "numbers > 0)")
        if F_given:
            raise chk.fail(f"[drive] F = {_show(raw['F'])}: ",
                           'must not be given with an oscillating velocity (the force on '
                           "the probe is measured; give V0, V1, omega)")
        if drive["V"] is not None:
            raise chk.fail(f"[drive] V = {_show(raw['V'])}: ",
                           'must not be given with mode = "oscillatory" (the velocity is '
                           "V0 + V1 sin(omega t): give V0, V1, omega)")
        drive["F"] = 0.0
        return
    if drive["mode"] == "oscillatory":
        if "V0" in osc:
            raise chk.fail(f"[drive] V0 = {_show(osc['V0'])}: ",
                           "needs V1 (the oscillating velocity V0 + V1 sin(omega t)); "
                           "with F1 give F0, F1 for an oscillating force, not V0")
        for k in ("F1", "omega"):
            if drive[k] is None:
                raise chk.fail('[drive] mode = "oscillatory": ',
                               f"needs {k} (F(t) = F0 + F1 sin(omega t), or V1 in place "
                               f"of F1 for V(t) = V0 + V1 sin(omega t); F1, V1 and omega "
                               f"finite numbers > 0)")
        if F_given and drive["F"] != drive["F0"]:
            raise chk.fail(f"[drive] F = {_show(raw['F'])}: ",
                           'must not be given with mode = "oscillatory" (the force is '
                           "F0 + F1 sin(omega t): give F0, F1, omega)")
        drive["F"] = drive["F0"]
    elif osc:
        k = next(iter(osc))
        what = ("the velocity V0 + V1 sin(omega t)" if k in ("V0", "V1")
                else "the force F0 + F1 sin(omega t)")
        raise chk.fail(f"[drive] {k} = {_show(osc[k])}: ",
                       f'needs mode = "oscillatory" ({what})')
    if drive["mode"] == "velocity":
        if drive["V"] is None:
            raise chk.fail('[drive] mode = "velocity": ',
                           "needs V, the prescribed probe x velocity (a finite number > 0)")
        if F_given:
            raise chk.fail(f"[drive] F = {_show(raw['F'])}: ",
                           'must not be given with mode = "velocity" (the force on the '
                           "probe is measured; give V)")
        drive["F"] = 0.0
    else:
        if drive["V"] is not None:
            raise chk.fail(f"[drive] V = {_show(raw['V'])}: ",
                           'needs mode = "velocity" (with mode = "force" the probe is '
                           "driven by F)")
        if drive["transverse"] != "free":
            raise chk.fail(f"[drive] transverse = {_show(raw['transverse'])}: ",
                           'needs a prescribed velocity (mode = "velocity", or '
                           '"oscillatory" with V1): a force-driven probe moves freely')
