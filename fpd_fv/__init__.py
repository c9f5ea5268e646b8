"""fpd_fv: Fluid Particle Dynamics (FPD) and relaxation dynamics (RD) of a probe
particle dragged through a 2D athermal suspension, on a MAC finite-volume grid.

Lattice units throughout: spacing 1, fluid density rho, solvent viscosity eta_s,
time rho * 1**2 / eta_s.  See ``docs/physics.md`` (the model, units, measured quantities) and README.md.
"""

__version__ = "0.1.0.dev0"
