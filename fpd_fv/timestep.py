"""The time step policy, in one place: a fixed ``[run] dt``, or adaptive stepping.

The case's ``run.dt`` is the only source of a fixed step: :mod:`fpd_fv.config`
resolves it (the explicit FPD scheme gets the published 0.004, or 0.8 of its diffusion
limit); ``None`` means adaptive (the implicit scheme and RD, whatever their
``scheme``).  Adaptive, from ``dt_init`` when the drag is switched on::

    dt_{n+1} = min(dt_max, dt_growth * h_n, cfl / max|v|, max_disp / max|V_i|)

with ``cfl / max|v|`` and ``max_disp / max|V_i|`` the method's bound
(:meth:`fpd_fv.methods.base.Method.max_dt`).  Every step ``h = min(dt, t_end - t)``
lands the last step on ``t_end``; a step shortened that way does not set the next one.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

__all__ = ["TimeStep"]


@dataclass(frozen=True)
class TimeStep:
    """The dt policy of a case's ``[run]`` (see the module docstring).

    ``fixed`` [tau]: the fixed step, or None for adaptive stepping bounded by
    ``dt_init`` (first step), ``dt_max``, ``cfl``, ``max_disp`` [lattice units] and
    ``growth`` per step.
    """

    fixed: float | None
    dt_init: float
    dt_max: float
    cfl: float
    max_disp: float
    growth: float

    @classmethod
    def of(cls, case) -> "TimeStep":
        r = case.run
        return cls(r.dt, r.dt_init, r.dt_max, r.cfl, r.max_disp, r.dt_growth)

    @property
    def adaptive(self) -> bool:
        return self.fixed is None

    def initial(self) -> float:
        """The step carried into the first step of a run."""
        return self.fixed if self.fixed is not None else self.dt_init

    def choose(self, dt: float, method, t: float, t_end: float = math.inf):
        """``(h, dt_next)``: the step ``h`` to take from time ``t`` with the carried
        step ``dt`` and the method's bound, and the step to carry into the next one."""
        if self.fixed is not None:
            return min(dt, t_end - t), dt
        dt = min(self.dt_max, dt, method.max_dt(self.cfl, self.max_disp))
        h = min(dt, t_end - t)
        return h, (h * self.growth if h == dt else dt)

    def describe(self) -> str:
        """The policy as one log line."""
        if self.fixed is not None:
            return f"time step: fixed dt={self.fixed:g}"
        return (f"time step: adaptive, dt_init={self.dt_init:g} dt_max={self.dt_max:g} "
                f"cfl={self.cfl:g} max_disp={self.max_disp:g} growth={self.growth:g}")
