"""The sections every method reads (one frozen dataclass each) and the names the schema
allows in them (docs/physics.md §8); a method's own sections are in its spec
(fpd_fv/methods/*_case.py)."""
from __future__ import annotations

from dataclasses import dataclass

CASE_FILE = "case.toml"
#: where the averaging window starts (fpd_fv.analysis.drag.WINDOW_RULES)
WINDOW_RULES = ("travel", "time")

# --------------------------------------------------------------------------- sections


@dataclass(frozen=True)
class System:
    """The box and its particles.

    L [lattice units]: side of the periodic square box.  phi: requested area fraction
    (the realised one is reported by the run).  probe: species of the dragged particle
    ("A" or "B"; it is particle 0).  seed: seed of the random start.
    a_A, a_B [lattice units]: radii of the two species.
    """

    L: int
    phi: float
    probe: str
    seed: int
    a_A: float
    a_B: float


#: how the probe is driven: a constant force, or a prescribed x velocity
DRIVE_MODES = ("force", "velocity", "oscillatory")
#: the fewest steps a period of an oscillatory drive may take (the dt policy caps dt
#: at period / STEPS_PER_PERIOD; a fixed dt beyond it is refused)
STEPS_PER_PERIOD = 32
#: the probe's y motion in velocity mode: free, or held at zero
TRANSVERSE = ("free", "fixed")


@dataclass(frozen=True)
class Drive:
    """How the probe is driven along +x.

    mode "force" (the default): the constant force F [rho*l^4/tau^2 per unit length].
    mode "velocity": the probe's x velocity is held at V [lattice units / tau] and the
    force that takes is measured (F is then 0 in the resolved case: the force is an
    output).  transverse: the probe's y motion in velocity mode, "free" (the default;
    only x is constrained) or "fixed" (held at zero, a second constraint force).
    mode "oscillatory": the force F(t) = F0 + F1 sin(omega t) along x (F = F0 in the
    resolved case), omega [1/tau] > 0, F1 > 0; or, with V1 in place of F1, the
    prescribed x velocity V(t) = V0 + V1 sin(omega t) (F = 0, V None in the resolved
    case: the force is measured; transverse as in mode "velocity").  Either response
    is the complex drag C*(omega) (docs/physics.md §5.14).
    """

    F: float
    mode: str = "force"
    V: float | None = None
    transverse: str = "free"
    F0: float = 0.0
    F1: float | None = None
    omega: float | None = None
    V0: float = 0.0
    V1: float | None = None

    @property
    def velocity(self) -> bool:
        """True for a prescribed probe velocity (mode "velocity", or an oscillating
        velocity)."""
        return self.mode == "velocity" or self.oscillating_velocity

    @property
    def oscillatory(self) -> bool:
        """True for an oscillating drive, of the force or of the velocity (mode
        "oscillatory")."""
        return self.mode == "oscillatory"

    @property
    def oscillating_velocity(self) -> bool:
        """True for the oscillating prescribed velocity (mode "oscillatory" with V1)."""
        return self.mode == "oscillatory" and self.V1 is not None

    @property
    def has_steady_part(self) -> bool:
        """False for an oscillating drive without offset (F0 = 0, or V0 = 0): it has no
        steady drag to measure."""
        if not self.oscillatory:
            return True
        return (self.V0 if self.oscillating_velocity else self.F0) > 0.0

    @property
    def V_steady(self) -> float | None:
        """The prescribed velocity's steady part: V, or V0 of an oscillating velocity
        (None for a force drive)."""
        if self.mode == "velocity":
            return self.V
        return self.V0 if self.oscillating_velocity else None

    def velocity_at(self, t: float) -> float | None:
        """The prescribed probe x velocity at time ``t``: V, or V0 + V1 sin(omega t);
        None for a force drive."""
        if self.oscillating_velocity:
            import math

            return self.V0 + self.V1 * math.sin(self.omega * t)
        return self.V if self.mode == "velocity" else None

    def acceleration_at(self, t: float) -> float:
        """d/dt of the prescribed velocity at ``t``: V1 omega cos(omega t), else 0."""
        if self.oscillating_velocity:
            import math

            return self.V1 * self.omega * math.cos(self.omega * t)
        return 0.0

    def displacement(self, t: float, dt: float) -> float:
        """The prescribed velocity integrated exactly over [t, t + dt]."""
        if self.oscillating_velocity:
            import math

            w = self.omega  # cos(wt) - cos(w(t + dt)), without its cancellation
            return (self.V0 * dt + 2.0 * self.V1 / w * math.sin(w * (t + 0.5 * dt))
                    * math.sin(0.5 * w * dt))
        return self.V * dt

    @property
    def period(self) -> float | None:
        """2 pi / omega of an oscillatory drive (None otherwise)."""
        import math

        return 2.0 * math.pi / self.omega if self.oscillatory else None

    def force(self, t: float) -> float:
        """The force on the probe along x at time ``t``: F, or F0 + F1 sin(omega t)
        (0 with a prescribed velocity: its force is measured)."""
        if self.velocity:
            return 0.0
        if self.oscillatory:
            import math

            return self.F0 + self.F1 * math.sin(self.omega * t)
        return self.F


@dataclass(frozen=True)
class Fluid:
    """rho: fluid density.  eta_s, eta_p: solvent and particle viscosity.
    xi [lattice units]: width of the particle interface in the smooth profile."""

    rho: float
    eta_s: float
    eta_p: float
    xi: float


@dataclass(frozen=True)
class Potential:
    """U(R) = epsilon (sigma_ij/R)^36; cutoff [units of sigma_ij = a_i + a_j]."""

    epsilon: float
    cutoff: float


@dataclass(frozen=True)
class Run:
    """Time stepping and reporting.

    t_end [tau]: simulated time.  dt [tau]: fixed step, or None for adaptive stepping
    bounded by dt_init (first step), dt_max, the advection number cfl, max_disp
    [lattice units per step] and the growth factor dt_growth per step.
    transient: fraction of the run discarded before averaging.
    progress_every [wall seconds]: terminal progress refresh.  log_every [steps].
    stuck_travel [a_probe]: a probe that travels less than this over the averaging
    window, or whose mean velocity is not above three standard errors, is stuck (in
    the lab frame: the ``stuck`` flag of the tables).
    window: where the averaging window starts: "travel" (default with hosts) once the
    probe has travelled window_travel [L] from its start (the ``transient`` fraction
    when it never gets that far), "time" (default for a lone probe, phi = 0) after the
    ``transient`` fraction of the run.
    flow_travel, arrest_travel [a_probe]: the thresholds of the motion state relative
    to the packing (docs/physics.md §5.13): flowing needs at least flow_travel of
    relative travel over the window, stuck less than arrest_travel.
    """

    t_end: float
    dt: float | None
    dt_init: float
    dt_max: float
    cfl: float
    max_disp: float
    dt_growth: float
    transient: float
    progress_every: float
    log_every: int
    stuck_travel: float = 0.01
    window: str = "travel"
    window_travel: float = 1.0
    flow_travel: float = 2.0
    arrest_travel: float = 0.1

    @property
    def adaptive(self) -> bool:
        """True when the step is chosen adaptively (no fixed dt)."""
        return self.dt is None


@dataclass(frozen=True)
class Output:
    """What is written and how often (schedules in simulated time are deterministic,
    so a resumed run writes exactly the records of an uninterrupted one).

    probe_every [steps]: probe time series cadence.  particles_every [tau]: particle
    snapshots (particles.nc; 0 = none).  fields_every [tau]: FPD field snapshots
    (fields.nc; 0 = none).  means_every [tau]: probe-frame accumulators (means.nc).
    checkpoint_every [wall seconds]: checkpoint cadence (and at start, end, SIGINT,
    SIGTERM).
    """

    probe_every: int
    particles_every: float
    fields_every: float
    means_every: float
    checkpoint_every: float
