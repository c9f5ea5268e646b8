"""Dynamics methods behind one interface, in a registry.

A method owns its state and advances it by ``step(dt)``; the run loop in
:mod:`fpd_fv.simulation` never asks which method it drives.  Interface::

    m = METHODS[name](case, positions, radius)
    m.step(dt) -> StepInfo     # advance by dt, return per-step diagnostics
    m.max_dt() -> float        # stability/accuracy bound for the next step
    m.t, m.nstep, m.pos (N, 2, unwrapped), m.vel (N, 2)
"""
from __future__ import annotations

from dataclasses import dataclass

METHODS: dict[str, type] = {}


def register(name):
    def deco(cls):
        METHODS[name] = cls
        cls.name = name
        return cls
    return deco


@dataclass
class StepInfo:
    """Diagnostics of one step, probe (particle 0) components along x and y."""

    t: float
    dt: float
    probe_x: float
    probe_y: float
    probe_vx: float
    probe_vy: float
    fluid_fx: float
    fluid_fy: float
    solid_fx: float
    solid_fy: float
    solver_iters: int = 0
    solver_kind: str = ""


def get_method(name):
    # import for registration side effects
    from . import fpd  # noqa: F401
    from . import rd  # noqa: F401

    return METHODS[name]  # KeyError for a method that is not registered
