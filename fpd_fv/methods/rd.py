"""Relaxation dynamics (RD): inertia, Stokes friction, no fluid; docs/physics.md §4.

Equation of motion of particle i (lattice units; no counter force, no rotation)::

    dR_i/dt = V_i,
    M_i dV_i/dt = -zeta_i V_i + (Omega'_i/Omega_i) F_i^p + (Omega'_0/Omega_0) F delta_i0 e_x

with M_i = rho Omega_i [mass per length], Omega_i = sum phi_i, Omega'_i = sum phi_i^2 on
the unit lattice (:func:`fpd_fv.profile.shape_factors`, the values FPD uses), F_i^p the
soft-core pair force (docs/physics.md §2.2), zeta_i [force / velocity] the single-particle FPD
drag C_D^(1)(L, a_i) of the single-particle drag table (:mod:`fpd_fv.friction`), which
the run hands to the method, or the case's ``[rd] zeta_A``, ``zeta_B``.

Integrator: exponential velocity Verlet, exact for the friction.  With g = zeta/M,
E = exp(-g dt), a = force/M::

    R_{n+1} = R_n + phi1 V_n + phi2 a_n,         phi1 = (1 - E)/g,  phi2 = (dt - phi1)/g
    V_{n+1} = E V_n + c0 a_n + c1 a_{n+1},
    c0 = int_0^dt e^{-g(dt-s)} (1 - s/dt) ds = dt (1 - E - x E)/x^2,
    c1 = int_0^dt e^{-g(dt-s)} s/dt ds       = dt (x - 1 + E)/x^2,      x = g dt.

The velocity integrates the force interpolated linearly over the step, the position
uses the force at the start (as in velocity Verlet): exact for a constant force,
second order otherwise, and velocity Verlet itself as g -> 0.  The force at R_{n+1}
is kept as a_n of the next step, so a step costs one force evaluation.  The
coefficients use expm1 and, for x < 0.1, their Taylor series (no cancellation).
"""
from __future__ import annotations

import logging
import math

import numpy as np
from numba import njit

from ..errors import CaseError
from ..friction import DragTable
from ..profile import shape_factors
from .base import Method, StepInfo

_SERIES_X = 0.1
_SERIES_TERMS = 14  # x^14/14! < 1e-25 at x = 0.1


def exp_coefficients(g, dt):
    """(E, phi1, phi2, c0, c1) of the exponential integrator for rate g [1/time] and
    step dt [time]; see the module docstring.  g = 0 gives velocity Verlet's
    (1, dt, dt^2/2, dt/2, dt/2)."""
    x = g * dt
    E = math.exp(-x)
    if x < _SERIES_X:
        # int_0^1 e^{-xw} dw, int_0^1 w e^{-xw} dw, int_0^1 (1-w) e^{-xw} dw as series
        f0 = f1 = f2 = 0.0
        term = 1.0  # (-x)^k / k!
        for k in range(_SERIES_TERMS):
            f0 += term / (k + 1)
            f1 += term / (k + 2)
            f2 += term / ((k + 1) * (k + 2))
            term *= -x / (k + 1)
        phi1 = dt * f0
        phi2 = dt * dt * f2  # (dt - phi1)/g = dt^2 int_0^1 (1-w) e^{-xw} dw
        c0 = dt * f1
        c1 = dt * f2
    else:
        em = -math.expm1(-x)  # 1 - E
        phi1 = dt * em / x
        phi2 = dt * dt * (x - em) / (x * x)
        c0 = dt * (em - x * E) / (x * x)
        c1 = dt * (x - em) / (x * x)
    return E, phi1, phi2, c0, c1


@njit(cache=True)
def _drift(pos, vel, acc, sp, phi1, phi2):
    """R += phi1[s] V + phi2[s] a, per particle of species s = sp[i]."""
    for i in range(pos.shape[0]):
        s = sp[i]
        for k in range(2):
            pos[i, k] += phi1[s] * vel[i, k] + phi2[s] * acc[i, k]


@njit(cache=True)
def _kick(vel, acc_old, acc_new, sp, E, c0, c1):
    """V = E[s] V + c0[s] a_n + c1[s] a_{n+1}."""
    for i in range(vel.shape[0]):
        s = sp[i]
        for k in range(2):
            vel[i, k] = E[s] * vel[i, k] + c0[s] * acc_old[i, k] + c1[s] * acc_new[i, k]


@njit(cache=True)
def _accel(fpart, sp, ratio, inv_mass, F0, acc):
    """a_i = [(Omega'/Omega)_s F_i^p + F0 delta_i0 e_x] / M_s."""
    for i in range(fpart.shape[0]):
        s = sp[i]
        acc[i, 0] = ratio[s] * fpart[i, 0] * inv_mass[s]
        acc[i, 1] = ratio[s] * fpart[i, 1] * inv_mass[s]
    acc[0, 0] += F0 * inv_mass[sp[0]]


@njit(cache=True)
def _max_speed(vel):
    m = 0.0
    for i in range(vel.shape[0]):
        for k in range(2):
            v = abs(vel[i, k])
            if v > m:
                m = v
    return m


class RD(Method):
    """RD state and step (the :class:`~fpd_fv.methods.base.Method` contract).

    Parameters
    ----------
    case : fpd_fv.config.Case (``system``, ``drive``, ``fluid`` for rho and xi,
        ``rd`` for friction overrides)
    pos : (N, 2) float array, initial centres (particle 0 is the probe)
    radius : (N,) float array; radius a_A is species A, anything else species B
    interactions : object with ``compute(pos, force)`` filling the pair forces (N, 2),
        or None (the lone probe).
    table : fpd_fv.friction.DragTable (None: the packaged table), where the friction
        comes from unless the case overrides it.
    friction : optional (zeta_A, zeta_B, sources) to bypass the case/table lookup.

    No lattice fields; the summary adds zeta_A, zeta_B, zeta_source, and C_D1 is the
    probe species' zeta (the drag of a lone RD probe).

    Attributes: t, nstep, pos (N, 2, unwrapped), vel (N, 2), F, F_eff, Omega0, Omega0p,
    zeta_A, zeta_B, zeta_source ({"A": info, "B": info}), zeta (N,), mass (N,).
    """

    name = "rd"

    def __init__(self, case, pos, radius, interactions=None, table=None, friction=None):
        s = case.system
        self.probe_species = s.probe
        self.L = s.L
        self.rho, self.xi = case.fluid.rho, case.fluid.xi
        self.pos = np.array(pos, dtype=np.float64).reshape(-1, 2)
        self.radius = np.asarray(radius, dtype=np.float64)
        self.N = self.pos.shape[0]
        self.vel = np.zeros_like(self.pos)
        self.interactions = interactions
        self.t = 0.0
        self.nstep = 0
        self.case = case
        self.table = DragTable() if table is None else table
        if friction is None:
            friction = self.table.case_friction(case)
        self.zeta_A, self.zeta_B, self.zeta_source = friction
        # species 0 = A, 1 = B (by radius)
        self._sp = np.where(self.radius == s.a_A, 0, 1).astype(np.int64)
        radii = (s.a_A, s.a_B)
        self._zeta = np.array([self.zeta_A, self.zeta_B])
        shapes = [shape_factors(a, self.xi) for a in radii]
        self._Omega = np.array([o for o, _ in shapes])
        self._ratio = np.array([o2 / o for o, o2 in shapes])
        self._mass = self.rho * self._Omega
        self._inv_mass = 1.0 / self._mass
        self._g = self._zeta / self._mass
        logging.getLogger("fpd_fv").info(
            "RD friction: zeta_A=%.6g (%s), zeta_B=%.6g (%s); M/zeta = %.4g, %.4g",
            self.zeta_A, self.zeta_source["A"], self.zeta_B, self.zeta_source["B"],
            *(1.0 / self._g))
        # the drive, with the probe's own shape factors (its radius may differ from both
        # species)
        self._init_drive(case, self.radius[0], self.xi)
        self._fpart = np.zeros_like(self.pos)
        self._wrap = np.zeros_like(self.pos)
        self._acc = np.zeros_like(self.pos)
        self._acc_new = np.zeros_like(self.pos)
        self._coef_dt = None
        self._coef = None
        #: prescribed probe velocity components (x, or x and y), or None (force mode)
        self._held = self.held
        if self._held is not None:
            self.vel[0, :len(self._held)] = self._held
        self._drive = np.array([self.F, 0.0])
        self._forces(self._acc, self.t)
        if self._held is not None:
            self._hold_force(self.t)

    @classmethod
    def check_case(cls, case, table):
        """The friction zeta_A, zeta_B must be in the case or in the drag table."""
        try:
            table.case_friction(case)
        except LookupError as exc:
            raise CaseError(f"case.toml: RD needs the friction zeta_A, zeta_B: {exc}") from None

    def reference_drag(self):
        """The probe species' zeta: the drag of a lone RD probe."""
        sp = self.probe_species
        return (self.zeta_A if sp == "A" else self.zeta_B), self.zeta_source[sp]

    def reference_drag_stokes(self):
        """The Stokes-limit C_D^(1) of the probe from the drag table (F -> 0 of the
        inertial law fitted to the computed sizes)."""
        return self.table.probe_stokes_drag(self.case)

    def summary_entries(self, C_D, steps_by_kind):
        out = dict(zeta_A=self.zeta_A, zeta_B=self.zeta_B, zeta_source=dict(self.zeta_source))
        out.update(super().summary_entries(C_D, steps_by_kind))
        return out

    @property
    def pair_force(self):
        """(N, 2) pair forces F_i^p of the last force evaluation, at the current
        positions (read-only)."""
        v = self._fpart.view()
        v.flags.writeable = False
        return v

    @property
    def zeta(self):
        """(N,) friction of each particle."""
        return self._zeta[self._sp]

    @property
    def mass(self):
        """(N,) mass rho Omega_i of each particle."""
        return self._mass[self._sp]

    def _forces(self, acc, t):
        """Pair forces at the current positions into _fpart, accelerations into acc,
        with the drive at time ``t`` (the positions' time)."""
        if self.interactions is not None:
            np.mod(self.pos, self.L, out=self._wrap)
            self.interactions.compute(self._wrap, self._fpart)
        self._drive_accel(acc, t, rows=self.N)

    def _drive_accel(self, acc, t, rows):
        """The accelerations of the first ``rows`` particles from the pair forces of
        _fpart and the drive at time ``t`` (only row 0, the probe, feels the drive)."""
        F = self.drive_force(t)
        self._acc_t = t
        if self._held is None:
            self._drive[0] = F
        _accel(self._fpart[:rows], self._sp[:rows], self._ratio, self._inv_mass,
               self.Omega0p / self.Omega0 * F, acc[:rows])

    def _coefficients(self, dt):
        if dt != self._coef_dt:
            c = np.array([exp_coefficients(g, dt) for g in self._g])  # (2 species, 5)
            self._coef = tuple(np.ascontiguousarray(c[:, k]) for k in range(5))
            self._coef_dt = dt
        return self._coef

    def _hold_force(self, t):
        """The drive force that holds the prescribed velocity at time ``t``: the probe's
        equation gives (Omega'_0/Omega_0) F = M dV/dt + zeta V - (Omega'/Omega) F^p
        along each held component (pair forces at the current positions; dV/dt = 0
        but for an oscillating velocity's x component)."""
        r0 = self._ratio[self._sp[0]]
        z0 = self._zeta[self._sp[0]]
        m0 = 1.0 / self._inv_mass[self._sp[0]]
        for k, Vk in enumerate(self.held_at(t)):
            A = self.drive.acceleration_at(t) if k == 0 else 0.0
            self._drive[k] = ((m0 * A + z0 * Vk - r0 * self._fpart[0, k])
                              * self.Omega0 / self.Omega0p)

    def state_dict(self):
        """The dynamical state for checkpoints (forces are recomputed from positions)."""
        return {"t": self.t, "nstep": self.nstep, "pos": self.pos, "vel": self.vel}

    def load_state_dict(self, d):
        self.t = float(d["t"])
        self.nstep = int(d["nstep"])
        self.pos[...] = d["pos"]
        self.vel[...] = d["vel"]
        self._forces(self._acc, self.t)
        if self._held is not None:
            self._hold_force(self.t)

    def max_dt(self, cfl, max_disp):
        """Displacement bound max_disp / max|V_i| (``cfl`` has no meaning without a fluid)."""
        vmax = _max_speed(self.vel)
        return max_disp / vmax if vmax > 0 else math.inf

    def step(self, dt):
        if self.drive.oscillatory and self._acc_t != self.t:
            # the run loop's clock moved t off the running sum the drive at the end of
            # the last step was taken at: the probe's row again at the clock's t, as a
            # resumed run has it (the pair forces are those of the same positions)
            self._drive_accel(self._acc, self.t, rows=1)
        E, phi1, phi2, c0, c1 = self._coefficients(dt)
        held = self._held
        if held is not None:  # the probe's held components move at the prescribed V
            k = len(held)
            start = self.pos[0, :k].copy()
        _drift(self.pos, self.vel, self._acc, self._sp, phi1, phi2)
        if held is not None:  # the prescribed velocity integrated exactly over the step
            self.pos[0, 0] = start[0] + self.drive.displacement(self.t, dt)
            if k == 2:
                self.pos[0, 1] = start[1]
        self._forces(self._acc_new, self.t + dt)
        _kick(self.vel, self._acc, self._acc_new, self._sp, E, c0, c1)
        if held is not None:
            self._hold_force(self.t + dt)  # sets held to V(t + dt)
            self.vel[0, :k] = held
        self._acc, self._acc_new = self._acc_new, self._acc
        self.t += dt
        self.nstep += 1
        # solid force at the end of the step, where the reported velocity is
        r0 = self._ratio[self._sp[0]]
        return StepInfo(self.t, dt, self.pos[0, 0], self.pos[0, 1], self.vel[0, 0],
                        self.vel[0, 1], 0.0, 0.0, r0 * self._fpart[0, 0],
                        r0 * self._fpart[0, 1], 0, "rd", float(self._drive[0]),
                        float(self._drive[1]))
