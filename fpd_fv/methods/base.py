"""The whole contract between a dynamics method and the code that runs it.

The run loop (:mod:`fpd_fv.simulation`), the output and the summary talk to a method
only through this interface; none of them asks which method it is.  A method::

    m = Method(case, pos, radius, interactions=None, table=None)   # from a case and a start
    Method.check_case(case, table)      # its own case checks (CaseError), before a run
    m.max_dt(cfl, max_disp) -> float    # stability/accuracy bound for the next step
    m.step(dt) -> StepInfo              # advance by dt [tau]
    m.state_dict() / m.load_state_dict(d)   # the whole dynamical state, for checkpoints
    m.has_fields, m.fields(), m.mean_fields(), m.fields_finite()   # what it can record
    m.summary_entries(C_D, steps_by_kind) -> dict   # its keys of summary.json
    m.rest_frame_factor                 # C_D_rest / C_D (the study's frame)

Parameters of the constructor: ``case`` the validated :class:`fpd_fv.config.Case`
(lattice units), ``pos`` (N, 2) initial centres and ``radius`` (N,) radii [lattice
units] (particle 0 is the probe), ``interactions`` an object with ``compute(pos, force)``
filling the pair forces (N, 2) (:class:`fpd_fv.neighbors.PairForces`), or None for the
lone probe, and ``table`` the single-particle drag table
(:class:`fpd_fv.friction.DragTable`; None: the packaged one).

State every method keeps: ``t`` [tau], ``nstep``, ``pos`` (N, 2, unwrapped), ``vel``
(N, 2), ``N``, ``L``, ``radius``, ``interactions``; the drive ``F``, the probe's shape
factors ``Omega0`` = sum phi_0, ``Omega0p`` = sum phi_0^2 and the effective force
``F_eff = (Omega0p / Omega0) F`` (docs/physics.md §3.3; the force whose ratio to the probe
velocity is C_D); ``V``, the prescribed probe x velocity with ``[drive] mode =
"velocity"`` (None otherwise), where F = 0 and each step reports the force that held
V as ``StepInfo.drive_fx`` (and ``drive_fy`` with ``transverse = "fixed"``), and
``held`` the held components.  :meth:`Method._init_drive` sets them all;
:meth:`Method.drive_force` gives the drive at a time (an oscillatory drive).
"""
from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass
from typing import ClassVar

__all__ = ["Method", "StepInfo"]


@dataclass
class StepInfo:
    """Diagnostics of one step, probe (particle 0) components along x and y.

    ``t`` [tau] the time at the end of the step, ``dt`` its length; ``probe_*`` the
    probe's unwrapped position and velocity; ``fluid_f*``, ``solid_f*`` the fluid and
    solid (pair) forces on it; ``solver_iters`` and ``solver_kind`` what the step's
    solver did (counted per kind in summary.json ``solver_steps``); ``drive_fx``,
    ``drive_fy`` the force the drive applied to the probe in the step: (F, 0) with
    ``[drive] mode = "force"``, the force that held the prescribed velocity with
    ``mode = "velocity"``.
    """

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
    drive_fx: float = 0.0
    drive_fy: float = 0.0


class Method(ABC):
    """Base of every dynamics method (see the module docstring for the contract)."""

    #: the registry name (``[method] name``), set by each subclass
    name: ClassVar[str] = ""
    #: whether the method carries lattice fields: fields.nc snapshots
    #: (:meth:`fields`), flow and dissipation maps (:meth:`mean_fields`)
    has_fields: ClassVar[bool] = False

    t: float
    nstep: int

    # -- the drive, shared -----------------------------------------------------------

    def _init_drive(self, case, probe_radius: float, xi: float) -> None:
        """Set the drive state every method keeps (the module docstring): ``F``, the
        probe's shape factors ``Omega0``, ``Omega0p``, ``F_eff``, ``V`` and ``held``,
        the prescribed probe velocity components (``[V]``, or ``[V, 0]`` with
        ``transverse = "fixed"``; None with ``mode = "force"``)."""
        import numpy as np

        from ..profile import shape_factors

        d = case.drive
        self.drive = d
        self.F = d.F
        self.Omega0, self.Omega0p = shape_factors(probe_radius, xi)
        self.F_eff = self.Omega0p / self.Omega0 * self.F
        self.V = d.V_steady
        self.held = (np.array([d.velocity_at(0.0), 0.0][:2 if d.transverse == "fixed" else 1])
                     if d.velocity else None)

    def held_at(self, t: float):
        """The prescribed probe velocity components at ``t`` (:attr:`held`, whose x
        entry follows an oscillating velocity); None with a force drive."""
        if self.held is not None and self.drive.oscillating_velocity:
            self.held[0] = self.drive.velocity_at(t)
        return self.held

    def drive_force(self, t: float) -> float:
        """The force the drive puts on the probe along x at time ``t``: F, or
        F0 + F1 sin(omega t) with ``[drive] mode = "oscillatory"`` (0 with a prescribed
        velocity, whose force is the constraint's)."""
        return self.drive.force(t) if self.drive.oscillatory else self.F

    # -- before a run ------------------------------------------------------------

    @classmethod
    def check_case(cls, case, table) -> None:
        """Raise :class:`fpd_fv.errors.CaseError` for a valid case this method cannot
        run (checked before anything is written).  ``table``: the drag table."""

    # -- the step ------------------------------------------------------------------

    @abstractmethod
    def max_dt(self, cfl: float, max_disp: float) -> float:
        """Largest step [tau] the method allows from the current state: ``cfl`` the
        advection number bound, ``max_disp`` [lattice units] the largest particle
        displacement per step."""

    @abstractmethod
    def step(self, dt: float) -> StepInfo:
        """Advance the state by ``dt`` [tau]; return the step's diagnostics."""

    # -- checkpoints -------------------------------------------------------------

    @abstractmethod
    def state_dict(self) -> dict:
        """The whole dynamical state as a flat dict of arrays and scalars."""

    @abstractmethod
    def load_state_dict(self, d: dict) -> None:
        """Restore the state written by :meth:`state_dict`."""

    # -- what it records ---------------------------------------------------------

    def fields(self) -> dict:
        """One snapshot of the (L, L) MAC fields for fields.nc: ``u`` (x-faces), ``v``
        (y-faces), ``p``, ``sumphi_c``, ``eta_c`` (centres), ``eta_n`` (nodes).  Only
        where :attr:`has_fields`."""
        raise NotImplementedError(f"{self.name}: no lattice fields")

    def mean_fields(self) -> dict:
        """Keyword arguments of :meth:`fpd_fv.output.ProbeFrameMeans.add` beyond the
        particles (``u, v, eta_c, eta_n, sumphi_c``); none without fields."""
        return {}

    def fields_finite(self) -> bool:
        """False when a lattice field has gone non-finite (the run loop's guard)."""
        return True

    # -- summary -------------------------------------------------------------------

    @abstractmethod
    def reference_drag(self) -> tuple[float | None, str]:
        """(C_D^(1), source): the drag of the probe alone, that C_D is compared with,
        and where the value comes from; None when it is unavailable."""

    @property
    def rest_frame_factor(self) -> float:
        """V_p / (V_p - V_rest), V_rest the mean velocity of everything but the probe
        (docs/physics.md §5.1): C_D_rest = C_D times this.  1 here: a method whose
        frame is a background at rest (RD's solvent)."""
        return 1.0

    def summary_entries(self, C_D, steps_by_kind: dict) -> dict:
        """This method's keys of summary.json: C_D1, C_D1_source and C_D_ratio =
        C_D / C_D1 (None for a stuck probe or a missing C_D1), the same with the
        Stokes-limit reference (C_D1_stokes, C_D1_stokes_source, C_D_ratio_stokes), and
        in subclasses what the method adds.  ``steps_by_kind``: steps per ``StepInfo.solver_kind``."""
        C1, src = self.reference_drag()
        C0, src0 = self.reference_drag_stokes()
        return {"C_D1": C1, "C_D1_source": src,
                "C_D_ratio": (C_D / C1) if (C_D is not None and C1) else None,
                "C_D1_stokes": C0, "C_D1_stokes_source": src0,
                "C_D_ratio_stokes": (C_D / C0) if (C_D is not None and C0) else None}

    def reference_drag_stokes(self) -> tuple[float | None, str]:
        """(C_D^(1) in the Stokes limit F -> 0, source) of the probe alone, the
        normaliser free of fluid inertia (docs/physics.md §5.1); None here."""
        return None, "unavailable: this method has no Stokes-limit reference"
