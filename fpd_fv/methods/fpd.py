"""Fluid Particle Dynamics (Tanaka & Araki, PRL 85, 1338 (2000)); docs/physics.md §3.

Equations (lattice units: spacing 1, rho, eta_s; time rho/eta_s)::

    rho (d_t v + v.grad v) = div[-p I + eta (grad v + grad v^T)] + f_p + f_d + f_d'
    div v = 0,   eta = eta_s + (eta_p - eta_s) sum_i phi_i
    f_p + f_d = sum_i (F_i^p + F delta_i0 e_x) phi_i / Omega_i,   f_d' = -(F / L^2) e_x
    V_i = sum phi_i v / Omega_i,   dR_i/dt = V_i

One step from t^n (fields u, v, p; profiles at R^n) to t^{n+1}:

1. forces at R^n, spread on the faces; the uniform counter force -F/L^2 on x-faces;
2.-4. the fluid step of :class:`fpd_fv.fluid.Fluid` with eta^n and f^n: "implicit"
   is SBDF2 (viscous stress implicit, u and v coupled; advection and forces
   extrapolated), "explicit" forward Euler (the published scheme); then the
   incremental FFT projection;
5. V^{n+1} = profile average of v^{n+1};  R^{n+1} = R^n + (dt/2) (V^n + V^{n+1})
   ("trapezoidal", the default: V^n and V^{n+1} are the particle velocities at t^n and
   t^{n+1}, so the displacement is second order in dt) or R^{n+1} = R^n + dt V^{n+1}
   ("euler", the published form and the default of the explicit scheme; first order);
   resample profiles.  V^0 = 0: the fluid starts at rest.

Total momentum: every flux-form stencil sums to zero over the periodic lattice, the
spread forces sum to F_i exactly and the counter force cancels F, the solver fixes
the uniform modes exactly; so sum(u), sum(v) stay at their initial zero to round-off.

Probe force decomposition (docs/physics.md §3.4 identity, discrete): the fluid force is
``sum_faces phi_0 (D[eta] v* - grad p^{n+1})`` (the stress that acted in the step),
the solid force ``(Omega'_0 / Omega_0) F_0^p`` with face sums.
"""
from __future__ import annotations

import logging
import math

import numpy as np
from numba import njit

from ..fluid import PRESSURE_PREDICTORS, PROJECTIONS, Constraint, Fluid
from ..friction import DragTable
from ..profile import Profiles
from ..viscous import ViscousSolver
from .base import Method, StepInfo
from .fpd_case import POSITION_UPDATES  # noqa: F401  (the particle updates; docstring, 5.)


@njit(cache=True)
def _patch_dot(phi, origin, field):
    """sum over one particle's patch of phi * field."""
    P = phi.shape[0]
    L = field.shape[0]
    s = 0.0
    for a in range(P):
        wi = (origin[0] + a) % L
        for b in range(P):
            s += phi[a, b] * field[wi, (origin[1] + b) % L]
    return s


class FPD(Method):
    """FPD state and step (the :class:`~fpd_fv.methods.base.Method` contract).
    Parameters come from the validated case (lattice units).

    Parameters
    ----------
    case : fpd_fv.config.Case
    pos : (N, 2) float array, initial centres (particle 0 is the probe)
    radius : (N,) float array
    interactions : object with ``compute(pos, force) -> None`` filling pair forces
        (N, 2), or None for no particle interactions (the lone probe).
    table : fpd_fv.friction.DragTable (None: the packaged table), for the reference
        drag C_D^(1) of the summary.

    Records the MAC fields (``has_fields``); its summary adds the viscous solver's
    ``amg_builds`` and ``solver_mean_iters``.
    """

    name = "fpd"
    has_fields = True

    def __init__(self, case, pos, radius, interactions=None, table=None):
        self.case = case
        self.table = DragTable() if table is None else table
        L = case.system.L
        fl = case.fluid
        self.L = L
        self.rho, self.eta_s, self.eta_p, self.xi = fl.rho, fl.eta_s, fl.eta_p, fl.xi
        self.scheme = case.scheme
        self.pos = np.array(pos, dtype=np.float64).reshape(-1, 2)
        self.radius = np.asarray(radius, dtype=np.float64)
        self.N = self.pos.shape[0]
        self.vel = np.zeros_like(self.pos)
        self.interactions = interactions
        self.t = 0.0
        self.nstep = 0
        self._fpart = np.zeros_like(self.pos)
        self._ftot = np.zeros_like(self.pos)
        self.trapezoidal = case.solver.position_update == "trapezoidal"
        self._vel_old = np.zeros_like(self.pos)
        self.prof = Profiles(L, self.radius, self.xi, self.eta_s, self.eta_p,
                             kind=case.solver.profile)
        self.prof.update(self._wrapped())
        s = case.solver
        self.solver = ViscousSolver(L, kind=case.solver_kind, rtol=s.rtol, maxiter=s.maxiter,
                                    rebuild_eta_change=s.rebuild_eta_change,
                                    rebuild_iter_factor=s.rebuild_iter_factor,
                                    fft_precision=s.fft_precision)
        self.fluid = Fluid(L, self.rho, self.scheme, self.solver,
                           rotational=PROJECTIONS[s.projection] * s.rotational_factor,
                           pressure_extrapolation=PRESSURE_PREDICTORS[s.pressure_predictor])
        self._fx, self._fy = np.zeros((L, L)), np.zeros((L, L))
        self._init_drive(case, self.radius[0], self.xi)
        self._constraint = None
        if self.held is not None:
            k = len(self.held)
            make = (lambda: ViscousSolver(L, kind=case.solver_kind, rtol=s.rtol,
                                          maxiter=s.maxiter,
                                          rebuild_eta_change=s.rebuild_eta_change,
                                          rebuild_iter_factor=s.rebuild_iter_factor,
                                          fft_precision=s.fft_precision))
            self._constraint = Constraint(
                [np.zeros(2 * L * L) for _ in range(k)], self._probe_average,
                self.held, [make() for _ in range(k)])
        self._drive = np.zeros(2)
        #: the largest |V_probe - V| of the fluid's own profile average before it is set
        #: to V (velocity mode; over the whole run, checkpointed)
        self.constraint_residual = 0.0

    def _probe_average(self, u, v):
        """The probe's profile averages (V_x[, V_y]) of a face field (u, v), with the
        profile of the current step."""
        pr = self.prof
        o0 = pr.origin[0]
        out = [_patch_dot(pr.phix[0], o0, u) / pr.omx[0]]
        if len(self._constraint.forces) == 2:
            out.append(_patch_dot(pr.phiy[0], o0, v) / pr.omy[0])
        return out

    def _unit_forces(self):
        """The constraint's unit force densities at the current profile: the probe's
        x (and y) force of amplitude 1 spread on its profile, less its uniform
        counter force, so that each sums to zero (momentum is kept)."""
        L = self.L
        n = L * L
        one = np.zeros((self.N, 2))
        for j, g in enumerate(self._constraint.forces):
            one[:] = 0.0
            one[0, j] = 1.0
            gx = g[:n].reshape(L, L)
            gy = g[n:].reshape(L, L)
            gx.fill(0.0)
            gy.fill(0.0)
            self.prof.spread(one, gx, gy)
            (gx if j == 0 else gy)[...] -= 1.0 / n

    def _wrapped(self):
        return np.mod(self.pos, self.L)

    def state_dict(self):
        """The whole dynamical state (flat dict of arrays and scalars) for checkpoints."""
        d = {"t": self.t, "nstep": self.nstep, "pos": self.pos, "vel": self.vel}
        d.update(self.fluid.state_dict())
        if self._constraint is not None:  # the responses' warm starts
            for j, sv in enumerate(self._constraint.solvers):
                d.update({f"csolver{j}.{k}": v for k, v in sv.state_dict().items()})
            d["drive"] = self._drive
            d["constraint_residual"] = self.constraint_residual
        return d

    def load_state_dict(self, d):
        self.t = float(d["t"])
        self.nstep = int(d["nstep"])
        self.pos[...] = d["pos"]
        self.vel[...] = d["vel"]
        self.fluid.load_state_dict(d)
        if self._constraint is not None:
            for j, sv in enumerate(self._constraint.solvers):
                pre = f"csolver{j}."
                sub = {k[len(pre):]: v for k, v in d.items() if k.startswith(pre)}
                if sub:
                    sv.load_state_dict(sub)
            # (a force-mode state, as benchmarks load, has neither)
            self._drive[:] = d.get("drive", self._drive)
            self.constraint_residual = float(d.get("constraint_residual", 0.0))
        self.prof.update(self._wrapped())

    @property
    def pair_force(self):
        """(N, 2) pair forces F_i^p of the last force evaluation, at R^n of the last
        step (read-only)."""
        v = self._fpart.view()
        v.flags.writeable = False
        return v

    # -- what it records ---------------------------------------------------------

    def fields(self):
        fl, pr = self.fluid, self.prof
        return dict(u=fl.u, v=fl.v, p=fl.p, sumphi_c=pr.sumphi_c, eta_c=pr.eta_c,
                    eta_n=pr.eta_n)

    def mean_fields(self):
        return dict(u=self.fluid.u, v=self.fluid.v, eta_c=self.prof.eta_c,
                    eta_n=self.prof.eta_n, sumphi_c=self.prof.sumphi_c)

    def fields_finite(self):
        return math.isfinite(self.fluid.max_speed())

    def reference_drag(self):
        """C_D^(1) of the probe from the drag table (computed or extrapolated)."""
        return self.table.probe_drag(self.case)

    def reference_drag_stokes(self):
        """The Stokes-limit C_D^(1) of the probe from the drag table (F -> 0 of the
        inertial law fitted to the computed sizes)."""
        return self.table.probe_stokes_drag(self.case)

    def summary_entries(self, C_D, steps_by_kind):
        solver = self.solver
        out = dict(amg_builds=solver.n_builds,
                   solver_mean_iters=solver.total_iters / max(solver.n_solves, 1))
        if self._constraint is not None:
            out["constraint_residual_max"] = self.constraint_residual
            cs = self._constraint.solvers
            out["constraint_mean_iters"] = (sum(sv.total_iters for sv in cs)
                                            / max(sum(sv.n_solves for sv in cs), 1))
        logging.getLogger("fpd_fv").info(
            "viscous solves: %d (%s), AMG builds: %d, mean CG iterations %.2f",
            solver.n_solves, steps_by_kind, solver.n_builds, out["solver_mean_iters"])
        out.update(super().summary_entries(C_D, steps_by_kind))
        return out

    @property
    def rest_frame_factor(self):
        """1 - Omega_0/L^2: the total momentum is zero (the counter force), so the
        fluid and hosts outside the probe's profile move on average at
        -Omega_0 V_p/(L^2 - Omega_0), and V_p - V_rest = V_p L^2/(L^2 - Omega_0)."""
        return 1.0 - self.Omega0 / float(self.L) ** 2

    def momentum(self):
        """Total fluid momentum (rho sum u, rho sum v) over the faces."""
        return self.fluid.momentum()

    def max_dt(self, cfl, max_disp):
        """Advective CFL and particle-displacement bounds for the next step."""
        umax = max(self.fluid.max_speed(), 1e-300)
        vmax = max(np.abs(self.vel).max(), 1e-300)
        return min(cfl / umax, max_disp / vmax)

    def step(self, dt):
        L = self.L
        prof, fl = self.prof, self.fluid
        # 1. forces at R^n, spread; uniform counter force
        if self.interactions is not None:
            self.interactions.compute(self._wrapped(), self._fpart)
        F = self.drive_force(self.t)  # at t^n, extrapolated by the step like f^n
        self._ftot[:] = self._fpart
        self._ftot[0, 0] += F
        self._fx.fill(0.0)
        self._fy.fill(0.0)
        prof.spread(self._ftot, self._fx, self._fy)
        self._fx -= F / (L * L)
        # 2.-4. fluid step with eta at R^n; a prescribed velocity adds the probe force
        # that holds it, solved within the step (fpd_fv.fluid.Fluid._constrain)
        c = self._constraint
        if c is not None:
            self._unit_forces()
            if self.drive.oscillating_velocity:  # the velocity at the end of the step
                c.target[0] = self.drive.velocity_at(self.t + dt)
        fl.step(dt, prof.eta_c, prof.eta_n, self._fx, self._fy, self.eta_p, constraint=c)
        if c is not None:
            self._drive[:len(c.amplitude)] = c.amplitude
        else:  # the drive at the end of the step, where the velocity is recorded
            self._drive[0] = self.drive_force(self.t + dt)
        k0x, k0y, o0 = prof.phix[0], prof.phiy[0], prof.origin[0]
        fluid_x = _patch_dot(k0x, o0, fl.stress_div_x) - _patch_dot(k0x, o0, fl.grad_p_x)
        fluid_y = _patch_dot(k0y, o0, fl.stress_div_y) - _patch_dot(k0y, o0, fl.grad_p_y)
        solid_x = prof.om2x[0] / prof.omx[0] * self._fpart[0, 0]
        solid_y = prof.om2y[0] / prof.omy[0] * self._fpart[0, 1]
        # 5. particles move with the new velocity averaged over their profiles
        self._vel_old[:] = self.vel  # V^n
        prof.average(fl.u, fl.v, self.vel)
        if c is not None:  # held to round-off already: keep the deviation, then the
            # prescribed values themselves
            k = len(c.target)
            dev = float(np.max(np.abs(self.vel[0, :k] - c.target)))
            self.constraint_residual = max(self.constraint_residual, dev)
            self.vel[0, :k] = c.target
        if self.trapezoidal:
            self.pos += (0.5 * dt) * (self._vel_old + self.vel)
        else:
            self.pos += dt * self.vel
        prof.update(self._wrapped())
        self.t += dt
        self.nstep += 1
        return StepInfo(self.t, dt, self.pos[0, 0], self.pos[0, 1], self.vel[0, 0],
                        self.vel[0, 1], fluid_x, fluid_y, solid_x, solid_y,
                        fl.last_iters + (sum(c.iters) if c is not None else 0), fl.last_kind,
                        float(self._drive[0]), float(self._drive[1]))
