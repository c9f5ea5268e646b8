"""Incompressible variable-viscosity Navier-Stokes step on the periodic MAC grid.

    rho (d_t v + v.grad v) = -grad p + div[eta (grad v + grad v^T)] + f,   div v = 0

One step, given the face force density f and the viscosity eta (centres, nodes).
With E = -rho div(v v) + f the explicit terms:

"implicit" (SBDF2: variable-step BDF2 for the stress, extrapolated explicit terms;
the first step is backward Euler / forward Euler), omega = dt_n / dt_{n-1},

    a0 = (1 + 2 omega) / (1 + omega),   a2 = omega^2 / (1 + omega)
    r  = (1 + omega) E^n - omega E^{n-1} + D[eta] v^n - grad p^n + a2 (rho/dt) dv^{n-1}
    (a0 rho/dt - D[eta]) dv = r,        dv^{n-1} = v^n - v^{n-1}

which is ``rho (a0 v^{n+1} - (1 + omega) v^n + a2 v^{n-1}) / dt = D v^{n+1} + E* - grad p``
written for the increment dv = v* - v^n.

"explicit" (the published scheme): dv = (dt/rho) (E^n + D[eta] v^n - grad p^n).

Then v* = v^n + dv; (dt/(a0 rho)) lap phi = div v*; v^{n+1} = v* - (dt/(a0 rho)) grad phi;
and the pressure update

    p^{n+1} = p^n + phi - chi eta div v*      (eta at the centres, where div v* lives)

chi = 0 is the standard incremental correction (always so for the explicit scheme,
where a0 = 1); chi = 1 its rotational form (Timmermans, Minev & van de Vosse 1996;
Guermond, Minev & Shen, CMAME 195, 6011 (2006); with a variable viscosity Deteix &
Yakoubi 2018), the implicit default.  Why it matters here: the step solves with
D[eta] v* where the coupled scheme has D[eta] v^{n+1}, and v* - v^{n+1} =
(dt/(a0 rho)) grad phi, so the momentum balance carries the splitting term
(dt/(a0 rho)) D[eta] grad phi.  For a uniform viscosity D grad phi = 2 eta grad lap phi
= 2 eta (a0 rho/dt) grad div v*, a pure gradient; the rotational term moves (half of) it
into the pressure, where it does no harm.  Inside near-rigid particles (eta = eta_p)
this is most of the splitting term: on correlated windows of dense suspensions
(L = 64, Phi = 0.5, the probe's displacement over T = 2000 against dt = 0.25) the
standard form is off by 0.20 %, 1.0 %, 3.5 % at dt = 4, 8, 16, the rotational form
by 0.024 %, 0.076 %, 0.21 % (docs/performance.md).

Predictor pressure (``pressure_extrapolation`` theta; the implicit default theta = 1,
docs/physics.md 7.6): the predictor carries grad p* with

    p* = p^n + theta (dt_n / dt_{n-1}) (p^n - p^{n-1}),   p^{n+1} = p* + phi - chi eta div v*

so that phi is the second difference of the pressure and the variable-viscosity
splitting term, which the rotational term cannot remove on the particle interfaces,
is second order: the probe's displacement error in a collision burst fell 19-fold at
dt = 16 (L = 64, Phi = 0.65).  theta = 1 narrows the stable range of chi (measured:
chi = 0-1 bounded to dt = 128, chi = 1.5 blows up; with theta = 0, chi = 2 is stable).

At a steady state E^n = E^{n-1}, dv^{n-1} = 0 and r = 0, so dv = 0, phi = 0 and
div v* = 0 whatever dt, the correction or the solver tolerance: the steady solution
carries no splitting or
iteration error.  Total momentum: every term of r sums to zero over the lattice
(given sum f = 0), so sum v stays zero to round-off.
"""
from __future__ import annotations

import numpy as np
from numba import njit, prange

from .operators import advection_faces_to_faces, grad_center_to_faces, stress_div_faces_to_faces
from .poisson import Projector
from .viscous import ViscousSolver

SCHEMES = ("implicit", "explicit")
#: predictor pressures of the implicit scheme and their theta in
#: p* = p^n + theta (dt_n/dt_{n-1}) (p^n - p^{n-1})  (0: p^n, the incremental form)
PRESSURE_PREDICTORS = {"extrapolated": 1.0, "constant": 0.0}
#: the largest step ratio dt_n/dt_{n-1} the predictor pressure extrapolates with
MAX_EXTRAPOLATION_RATIO = 2.0
#: pressure corrections of the implicit scheme and their factor chi in
#: p^{n+1} = p^n + phi - chi eta div v*  (0: the standard incremental form)
PROJECTIONS = {"standard": 0.0, "rotational": 1.0}


@njit(cache=True, parallel=True)
def _residual(adv_x, adv_y, fx, fy, sdx, sdy, gpx, gpy, rho, c1, c2, ex, ey, c3, dprev, out):
    """out = c1 E^n - c2 E^{n-1} + D v - grad p + c3 dv^{n-1}, flattened [x-faces, y-faces].

    All inputs are face fields (``*_x``/``x`` on x-faces, ``*_y``/``y`` on y-faces):
    advection div(v v), force density f, stress divergence D v (sd), grad p (gp).
    E^n = -rho div(v v) + f is formed here and stored into (ex, ey) for the next step,
    after its old content (E^{n-1}) has been used.
    """
    L = adv_x.shape[0]
    n = L * L
    for i in prange(L):
        for j in range(L):
            k = i * L + j
            e = -rho * adv_x[i, j] + fx[i, j]
            out[k] = c1 * e - c2 * ex[i, j] + sdx[i, j] - gpx[i, j] + c3 * dprev[k]
            ex[i, j] = e
            e = -rho * adv_y[i, j] + fy[i, j]
            out[n + k] = c1 * e - c2 * ey[i, j] + sdy[i, j] - gpy[i, j] + c3 * dprev[n + k]
            ey[i, j] = e


@njit(cache=True, parallel=True)
def _store_increment(u, v, uold, vold, out):
    """out = [u - uold, v - vold] flattened; then uold, vold = u, v."""
    L = u.shape[0]
    n = L * L
    for i in prange(L):
        for j in range(L):
            out[i * L + j] = u[i, j] - uold[i, j]
            out[n + i * L + j] = v[i, j] - vold[i, j]
            uold[i, j] = u[i, j]
            vold[i, j] = v[i, j]


@njit(cache=True, parallel=True)
def _extrapolate_pressure(p, p_prev, c):
    """p, p_prev = p + c (p - p_prev), p in place, one pass (no temporaries)."""
    L = p.shape[0]
    for i in prange(L):
        for j in range(L):
            pn = p[i, j]
            p[i, j] = pn + c * (pn - p_prev[i, j])
            p_prev[i, j] = pn


@njit(cache=True, parallel=True)
def _add_increment(u, v, dvel, scale):
    L = u.shape[0]
    n = L * L
    for i in prange(L):
        for j in range(L):
            u[i, j] += scale * dvel[i * L + j]
            v[i, j] += scale * dvel[n + i * L + j]


class Fluid:
    """Velocity (u on x-faces, v on y-faces), pressure (centres) and the step.

    Parameters
    ----------
    L : int, lattice size
    rho : fluid density
    scheme : "implicit" or "explicit"
    solver : ViscousSolver or None (built with defaults when None)
    advect : include the advection term (False gives the unsteady Stokes equation)
    rotational : chi of the pressure update (implicit scheme only; see the module
        docstring and :data:`PROJECTIONS`)
    """

    def __init__(self, L, rho=1.0, scheme="implicit", solver=None, advect=True, rotational=0.0,
                 pressure_extrapolation=0.0):
        if scheme not in SCHEMES:
            raise ValueError(f"scheme must be one of {SCHEMES}, got {scheme!r}")
        self.L, self.rho, self.scheme, self.advect = L, float(rho), scheme, advect
        self.rotational = float(rotational)
        shape = (L, L)
        self.u, self.v, self.p = np.zeros(shape), np.zeros(shape), np.zeros(shape)
        # every face field is named by what it holds; *_x on x-faces, *_y on y-faces
        self.adv_x, self.adv_y = np.zeros(shape), np.zeros(shape)  # div(v v)
        # D[eta] v: the stress divergence that acted in the step
        self.stress_div_x, self.stress_div_y = np.zeros(shape), np.zeros(shape)
        self.grad_p_x, self.grad_p_y = np.zeros(shape), np.zeros(shape)  # grad p^{n+1}
        self.r = np.zeros(2 * L * L)
        # SBDF2 history: E^{n-1} (faces), v^n (to form dv^{n-1}), dv^{n-1}, dt_{n-1}
        self.explicit_prev_x, self.explicit_prev_y = np.zeros(shape), np.zeros(shape)
        self.uold, self.vold = np.zeros(shape), np.zeros(shape)
        self.dprev = np.zeros(2 * L * L)
        self.dt_prev = None
        self.proj = Projector(L)
        self.solver = solver if solver is not None else ViscousSolver(L)
        self.last_iters = 0
        self.last_kind = scheme
        #: theta of the predictor pressure p^n + theta (dt/dt_prev)(p^n - p^{n-1})
        #: (0: p^n, the incremental scheme; implicit scheme only)
        self.pressure_extrapolation = float(pressure_extrapolation)
        self.p_prev = None  # p^{n-1}, once a step with theta != 0 has been taken

    #: attribute -> checkpoint key (the keys predate the attribute names and stay, so
    #: that checkpoints written by earlier versions resume)
    _ARRAYS = {"u": "u", "v": "v", "p": "p", "explicit_prev_x": "ex",
               "explicit_prev_y": "ey", "uold": "uold", "vold": "vold", "dprev": "dprev"}

    def state_dict(self):
        """Fields, pressure and the SBDF2 history (plus the solver's warm starts)."""
        d = {f"fluid.{key}": getattr(self, attr) for attr, key in self._ARRAYS.items()}
        if self.dt_prev is not None:
            d["fluid.dt_prev"] = self.dt_prev
        if self.p_prev is not None:
            d["fluid.pprev"] = self.p_prev
        d.update({f"solver.{k}": v for k, v in self.solver.state_dict().items()})
        return d

    def load_state_dict(self, d):
        for attr, key in self._ARRAYS.items():
            getattr(self, attr)[...] = d[f"fluid.{key}"]
        self.dt_prev = float(d["fluid.dt_prev"]) if "fluid.dt_prev" in d else None
        self.p_prev = np.array(d["fluid.pprev"], dtype=np.float64) if "fluid.pprev" in d else None
        self.solver.load_state_dict({k[7:]: v for k, v in d.items() if k.startswith("solver.")})

    def momentum(self):
        """Total momentum (rho sum u, rho sum v) over the faces."""
        return self.rho * self.u.sum(), self.rho * self.v.sum()

    def max_speed(self):
        return max(np.abs(self.u).max(), np.abs(self.v).max())

    def step(self, dt, eta_c, eta_n, fx, fy, eta_p=None, constraint=None):
        """Advance (u, v, p) by dt under force density (fx, fy) and viscosity eta.

        After the call ``self.stress_div_x, self.stress_div_y`` hold the stress divergence
        that acted in
        the step (at v* for the implicit scheme, v^n for the explicit one) and
        ``self.grad_p_x, self.grad_p_y`` the gradient of p^{n+1}.

        ``constraint``: a :class:`Constraint` whose averages of v^{n+1} are held at its
        targets by implicit force densities (a prescribed probe velocity); their
        amplitudes are left in ``constraint.amplitude``.
        """
        u, v, rho = self.u, self.v, self.rho
        if self.advect:
            advection_faces_to_faces(u, v, self.adv_x, self.adv_y)
        stress_div_faces_to_faces(u, v, eta_c, eta_n, self.stress_div_x, self.stress_div_y)
        theta = self.pressure_extrapolation if self.scheme == "implicit" else 0.0
        if theta:
            # predictor pressure p* = p^n + theta (dt/dt_prev) (p^n - p^{n-1}); the
            # projection's phi then carries only the change beyond the extrapolation
            if self.p_prev is not None and self.dt_prev is not None:
                # the step ratio is capped: a jump of dt (a fixed-dt run started from
                # a short step) would otherwise kick the pressure by the full ratio
                # (dt 20 -> 200: 10x the last change) and ring for tens of steps
                w = min(dt / self.dt_prev, MAX_EXTRAPOLATION_RATIO)
                _extrapolate_pressure(self.p, self.p_prev, theta * w)
            else:
                self.p_prev = self.p.copy()
        grad_center_to_faces(self.p, self.grad_p_x, self.grad_p_y)
        if self.scheme == "implicit" and self.dt_prev is None:
            self.uold[:] = u
            self.vold[:] = v
        if self.scheme == "implicit" and self.dt_prev is not None:
            w = dt / self.dt_prev
            a0, a2 = (1 + 2 * w) / (1 + w), w * w / (1 + w)
            c1, c2, c3 = 1 + w, w, a2 * rho / dt
        else:
            a0, c1, c2, c3 = 1.0, 1.0, 0.0, 0.0
        _residual(self.adv_x, self.adv_y, fx, fy, self.stress_div_x, self.stress_div_y,
                  self.grad_p_x, self.grad_p_y, rho,
                  c1, c2, self.explicit_prev_x, self.explicit_prev_y, c3, self.dprev, self.r)
        dt_eff = dt / a0  # the step "seen" by the implicit operator and the projection
        ep = None
        if self.scheme == "implicit":
            ep = float(eta_p) if eta_p is not None else float(max(eta_c.max(), eta_n.max()))
            dvel = self.solver.solve(eta_c, eta_n, rho, dt_eff, ep, self.r)
            _add_increment(u, v, dvel, 1.0)
            stress_div_faces_to_faces(u, v, eta_c, eta_n, self.stress_div_x, self.stress_div_y)
            self.last_iters, self.last_kind = self.solver.last_iters, self.solver.last_kind
        else:
            _add_increment(u, v, self.r, dt / rho)
            self.last_iters, self.last_kind = 0, "explicit"
        phi = self.proj.project(u, v, dt_eff / rho)
        self.p += phi
        if self.rotational and self.scheme == "implicit":
            # rotational pressure correction: p^{n+1} = p^n + phi - chi eta div v*
            self.p -= self.rotational * eta_c * self.proj.div
        if constraint is not None:
            self._constrain(constraint, dt_eff, eta_c, eta_n, ep)
        grad_center_to_faces(self.p, self.grad_p_x, self.grad_p_y)
        if self.scheme == "implicit":
            _store_increment(u, v, self.uold, self.vold, self.dprev)
            self.dt_prev = dt

    def _constrain(self, c, dt_eff, eta_c, eta_n, eta_p):
        """Add the constraint forces: amplitudes lam_j of the unit force densities g_j
        such that ``c.measure(v^{n+1}) = c.target``.

        The step is linear in a force density added to its right-hand side (not
        extrapolated: the constraint force is a multiplier at t^{n+1}, like the
        pressure), so v^{n+1} = v0 + sum_j lam_j P q_j with v0 the step without it,
        q_j the viscous response to g_j and P the projection; the k x k system
        ``W lam = target - measure(v0)``, W_ij = measure_i(P q_j), gives lam, and the
        constraint holds to round-off whatever the solver tolerance.  The stress
        divergence, the pressure and its rotational term are completed by the same
        superposition.
        """
        rho, L = self.rho, self.L
        n = L * L
        k = len(c.forces)
        b = np.asarray(c.measure(self.u, self.v), dtype=np.float64)
        W = np.empty((k, k))
        parts = []
        for j, g in enumerate(c.forces):
            if self.scheme == "implicit":
                q = c.solvers[j].solve(eta_c, eta_n, rho, dt_eff, eta_p, g)
                c.iters[j] = c.solvers[j].last_iters
            else:
                q = g * (dt_eff / rho)
            qu = q[:n].reshape(L, L).copy()
            qv = q[n:].reshape(L, L).copy()
            sdx, sdy = np.empty((L, L)), np.empty((L, L))
            if self.scheme == "implicit":
                stress_div_faces_to_faces(qu, qv, eta_c, eta_n, sdx, sdy)
            else:
                sdx.fill(0.0)
                sdy.fill(0.0)
            phi = self.proj.project(qu, qv, dt_eff / rho)
            div = self.proj.div.copy()
            W[:, j] = c.measure(qu, qv)
            parts.append((qu, qv, sdx, sdy, phi, div))
        lam = np.linalg.solve(W, np.asarray(c.target, dtype=np.float64) - b)
        for lj, (qu, qv, sdx, sdy, phi, div) in zip(lam, parts):
            self.u += lj * qu
            self.v += lj * qv
            self.p += lj * phi
            if self.scheme == "implicit":
                self.stress_div_x += lj * sdx
                self.stress_div_y += lj * sdy
                if self.rotational:
                    self.p -= (self.rotational * lj) * eta_c * div
        c.amplitude[:] = lam


class Constraint:
    """Linear constraints on the new velocity, held by implicit force densities.

    ``forces``: k flat face fields (2 L^2: x-faces then y-faces) g_j, the force
    densities of unit amplitude (each summing to zero, so momentum is kept);
    ``measure(u, v)``: the k constrained averages of a face field (linear);
    ``target``: (k,) their required values; ``solvers``: k viscous solvers for the
    responses to g_j (their own warm starts; the implicit scheme only).  After
    :meth:`Fluid.step`, ``amplitude`` (k,) holds the force of each, ``iters`` the CG
    iterations of each response.
    """

    def __init__(self, forces, measure, target, solvers=None):
        self.forces = list(forces)
        self.measure = measure
        self.target = np.asarray(target, dtype=np.float64)
        self.solvers = solvers
        k = len(self.forces)
        self.amplitude = np.zeros(k)
        self.iters = [0] * k
