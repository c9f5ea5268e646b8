"""Probe-frame accumulators (docs/physics.md §5.3-5.7): sums and counts, written to means.nc.

``means.nc`` is replaced atomically at every flush of the run's output and its
previous version kept as ``.means.prev.nc`` (:data:`MEANS_PREV`), so the state that
matches the checkpoint survives a crash between flush and checkpoint.
"""
from __future__ import annotations

import math
import os
from pathlib import Path

import netCDF4
import numpy as np

from ..particles import minimum_image
from .dissipation import dissipation_fields
from .netcdf import LATTICE, attr_value, variable

__all__ = ["ProbeFrameMeans", "default_bins", "MEANS_PREV"]

MEANS_PREV = ".means.prev.nc"


def default_bins(L: int) -> int:
    """Bins a side of the probe-frame particle maps: ``min(L, 256)``.

    One lattice unit per bin up to L = 256 (a_B = 6.4 spans 13 bins), coarser above
    (L = 1024: 4 units, a_p/2.2), so that a map stays <= 256^2 whatever L.  The
    analysis may coarsen by integer factors (the file keeps sums and counts).
    """
    return int(min(L, 256))


class ProbeFrameMeans:
    """Time-average accumulators in the probe's frame (docs/physics.md §5.3-5.7).

    Every map is centred on the probe R_0 (host positions relative to it, minimum
    image) with the drag along +x.  Particle maps use ``n_bins`` square bins a side
    of width ``L / n_bins`` covering the box, bin ``k`` spanning relative
    coordinates ``[-L/2 + k b, -L/2 + (k+1) b)``.  Flow and dissipation maps stay
    on the lattice: the field is rolled by the *nearest lattice shift*
    ``s = round(R_0)``, so map cell ``m`` (centre location) sits at relative
    position ``m - L//2 + 1/2 + (s - R_0)``, off by at most half a lattice spacing
    along each axis.  Everything is a sum over samples plus the sample counts, so
    runs (or pieces of a run) combine by adding; call :meth:`add` at equal time
    intervals (each sample has weight 1).

    Accumulated per sample (i != 0 are the hosts):

    * ``host_count[s, kx, ky]``: hosts of species s in the bin;
    * ``host_area[kx, ky]``: their areas pi a_i^2;
    * ``gp_sum``, ``gp_count``: sum of sigma^0 sigma^i / |sigma^0|^2 over hosts in the
      bin and how many terms (only samples with sigma^0 != 0 contribute;
      ``n_stress`` counts those samples).  G_p of docs/physics.md 5.5 is the
      delta-sum ``gp_sum / (n_stress b^2)`` (:func:`fpd_fv.analysis.maps.gp_maps`);
      ``gp_count`` serves only the separately named conditional mean
      ``gp_sum / gp_count``;
    * FPD (``u, v`` given): ``flow_u_sum, flow_v_sum, flow_uu_sum, flow_vv_sum,
      flow_uv_sum`` of the velocity averaged to cell centres (two-point averages);
      with ``eta_c, eta_n, sumphi_c`` also ``dissipation_sum`` (the docs/physics.md §5.7
      solvent dissipation density at centres) and the totals
      ``dissipation_total_sum``, ``dissipation_total_sqsum``,
      ``viscous_dissipation_total_sum`` (local-viscosity form).

    Displacement correlations G_u need positions at two times and are computed in
    the analysis from ``particles.nc`` (lags are set there, in units of the probe
    travel, which is only known once V_p is).
    """

    MAP_KEYS = ("host_count", "host_area", "gp_sum", "gp_count")
    FLOW_KEYS = ("flow_u_sum", "flow_v_sum", "flow_uu_sum", "flow_vv_sum", "flow_uv_sum")
    DISS_KEYS = ("dissipation_sum",)
    SCALARS = ("n_samples", "n_stress", "n_flow", "n_dissipation", "t_first", "t_last",
               "dissipation_total_sum", "dissipation_total_sqsum",
               "viscous_dissipation_total_sum")

    def __init__(self, L, radius, species, n_bins=None, eta_s=1.0, eta_p=50.0):
        self.L = int(L)
        self.radius = np.asarray(radius, dtype=np.float64)
        self.species = np.asarray(species, dtype=np.int8)
        self.n_bins = int(n_bins or default_bins(self.L))
        self.bin = self.L / self.n_bins
        self.eta_s, self.eta_p = float(eta_s), float(eta_p)
        nb, L_ = self.n_bins, self.L
        self.host_count = np.zeros((2, nb, nb))
        self.host_area = np.zeros((nb, nb))
        self.gp_sum = np.zeros((nb, nb))
        self.gp_count = np.zeros((nb, nb))
        self.flow_u_sum = np.zeros((L_, L_))
        self.flow_v_sum = np.zeros((L_, L_))
        self.flow_uu_sum = np.zeros((L_, L_))
        self.flow_vv_sum = np.zeros((L_, L_))
        self.flow_uv_sum = np.zeros((L_, L_))
        self.dissipation_sum = np.zeros((L_, L_))
        self.n_samples = self.n_stress = self.n_flow = self.n_dissipation = 0
        self.t_first = math.nan
        self.t_last = math.nan
        self.dissipation_total_sum = 0.0
        self.dissipation_total_sqsum = 0.0
        self.viscous_dissipation_total_sum = 0.0
        self._area = np.pi * self.radius ** 2

    # -- accumulation

    def bin_index(self, rel):
        """Flat bin index of relative positions ``rel`` (M, 2) in [-L/2, L/2)."""
        k = np.floor((rel + 0.5 * self.L) / self.bin).astype(np.int64) % self.n_bins
        return k[:, 0] * self.n_bins + k[:, 1]

    def add(self, t, pos, stress_trace, u=None, v=None, eta_c=None, eta_n=None,
            sumphi_c=None):
        """Accumulate one sample.

        t: simulation time; pos (N, 2) particle centres (wrapped or not);
        stress_trace (N,) sigma^i_aa; u (L, L) x-face and v (L, L) y-face velocities
        (FPD); eta_c (L, L) centre and eta_n (L, L) node viscosity, sumphi_c (L, L)
        sum_i phi_i at centres (FPD, for the dissipation).
        """
        pos = np.asarray(pos, dtype=np.float64)
        st = np.asarray(stress_trace, dtype=np.float64)
        nb2 = self.n_bins * self.n_bins
        rel = minimum_image(pos[1:] - pos[0], self.L)
        k = self.bin_index(rel)
        sp = self.species[1:].astype(np.int64)
        self.host_count += np.bincount(sp * nb2 + k, minlength=2 * nb2).reshape(
            2, self.n_bins, self.n_bins)
        self.host_area += np.bincount(k, weights=self._area[1:], minlength=nb2).reshape(
            self.n_bins, self.n_bins)
        s0 = st[0]
        if s0 != 0.0:
            self.gp_sum += np.bincount(k, weights=s0 * st[1:] / (s0 * s0),
                                       minlength=nb2).reshape(self.n_bins, self.n_bins)
            self.gp_count += np.bincount(k, minlength=nb2).reshape(self.n_bins, self.n_bins)
            self.n_stress += 1
        if u is not None:
            shift = self.L // 2 - np.rint(pos[0]).astype(np.int64) % self.L
            uc = 0.5 * (u + np.roll(u, -1, axis=0))  # x-faces (i, j+1/2) -> centres
            vc = 0.5 * (v + np.roll(v, -1, axis=1))  # y-faces (i+1/2, j) -> centres
            uc = np.roll(uc, shift, axis=(0, 1))
            vc = np.roll(vc, shift, axis=(0, 1))
            self.flow_u_sum += uc
            self.flow_v_sum += vc
            self.flow_uu_sum += uc * uc
            self.flow_vv_sum += vc * vc
            self.flow_uv_sum += uc * vc
            self.n_flow += 1
            if eta_c is not None and eta_n is not None and sumphi_c is not None:
                d_solv, d_visc = dissipation_fields(u, v, eta_c, eta_n, sumphi_c,
                                                    self.eta_s, self.eta_p)
                self.dissipation_sum += np.roll(d_solv, shift, axis=(0, 1))
                tot = float(d_solv.sum())
                self.dissipation_total_sum += tot
                self.dissipation_total_sqsum += tot * tot
                self.viscous_dissipation_total_sum += float(d_visc.sum())
                self.n_dissipation += 1
        if self.n_samples == 0:
            self.t_first = float(t)
        self.t_last = float(t)
        self.n_samples += 1

    # -- files

    def write(self, path: Path, attrs: dict) -> None:
        """Write all sums and counts to ``path`` (atomically: tmp file + rename)."""
        path = Path(path)
        tmp = path.with_name(f".{path.name}.tmp")
        nb, L = self.n_bins, self.L
        with netCDF4.Dataset(tmp, "w", format="NETCDF4") as ds:
            ds.setncatts({k: attr_value(v) for k, v in attrs.items()})
            ds.n_bins = nb
            ds.bin_width = self.bin
            ds.contents = ("sums over samples and sample counts, not means (runs and "
                           "pieces of runs combine by adding); maps in (Y, X) order")
            ds.means_variables = ("the means are in analysis.nc, written by fpd_fv "
                                  "analyze: number_density, relative_density, "
                                  "area_density, G_p, flow_u, flow_v, flow_dv, "
                                  "dissipation (fpd_fv.analysis.maps computes them)")
            ds.createDimension("species", 2)
            ds.createDimension("x_bin", nb)
            ds.createDimension("y_bin", nb)
            ds.createDimension("x_rel", L)
            ds.createDimension("y_rel", L)
            b = -0.5 * L + (np.arange(nb) + 0.5) * self.bin
            c = np.arange(L) - L // 2 + 0.5
            for name, vals, what in (("x_bin", b, "x"), ("y_bin", b, "y")):
                variable(ds, name, "f8", (name,), f"{what} from the probe",
                         lattice_units="l", comment=f"{what} of the bin centre relative "
                         f"to the probe (drag along +x); {LATTICE}")[:] = vals
            for name, vals, what in (("x_rel", c, "x"), ("y_rel", c, "y")):
                variable(ds, name, "f8", (name,), f"{what} from the probe",
                         lattice_units="l", comment=f"{what} of the lattice cell centre "
                         "relative to the probe (nearest lattice shift, error <= 1/2); "
                         f"{LATTICE}")[:] = vals
            sp = ds.createVariable("species", "i1", ("species",), fill_value=False)
            sp.long_name = "host species"
            sp.flag_values = np.array([0, 1], dtype=np.int8)
            sp.flag_meanings = "A B"
            sp[:] = [0, 1]
            cnt = "number of samples accumulated"
            scal = {
                "n_samples": ("i8", "number of samples (particle maps)"),
                "n_stress": ("i8", "samples with a nonzero probe stress trace (G_p)"),
                "n_flow": ("i8", "samples of the flow maps"),
                "n_dissipation": ("i8", "samples of the dissipation map and totals"),
                "t_first": ("f8", "time of the first sample"),
                "t_last": ("f8", "time of the last sample"),
                "dissipation_total_sum": ("f8", "sum over samples of the lattice sum of "
                                          "the solvent dissipation density"),
                "dissipation_total_sqsum": ("f8", "sum over samples of its square"),
                "viscous_dissipation_total_sum": ("f8", "sum over samples of the lattice "
                                                  "sum of 1/2 eta Gamma:Gamma (local eta)"),
            }
            for name, (dt, ln) in scal.items():
                variable(ds, name, dt, (), ln, comment=cnt if name.startswith("n_") else LATTICE)
                ds[name].assignValue(getattr(self, name))
            maps = {
                "host_count": (("species", "y_bin", "x_bin"),
                               "sum over samples of the number of hosts in the bin"),
                "host_area": (("y_bin", "x_bin"),
                              "sum over samples of the host areas pi a_i^2 in the bin"),
                "gp_sum": (("y_bin", "x_bin"), "sum over samples and hosts in the bin of "
                           "sigma^0_aa sigma^i_aa / (sigma^0_aa)^2"),
                "gp_count": (("y_bin", "x_bin"), "number of terms in gp_sum"),
            }
            flow = {
                "flow_u_sum": "sum over samples of the x velocity at cell centres",
                "flow_v_sum": "sum over samples of the y velocity at cell centres",
                "flow_uu_sum": "sum over samples of u u",
                "flow_vv_sum": "sum over samples of v v",
                "flow_uv_sum": "sum over samples of u v",
                "dissipation_sum": "sum over samples of the solvent dissipation density "
                                   "1/2 eta_s Gamma:Gamma (1 - sum phi)",
            }
            for name, (dims, ln) in maps.items():
                # the accumulators are [.., ix, iy]; the file holds (.., Y, X)
                variable(ds, name, "f8", dims, ln)[:] = \
                    np.swapaxes(getattr(self, name), -1, -2)
            for name, ln in flow.items():
                variable(ds, name, "f8", ("y_rel", "x_rel"), ln)[:] = getattr(self, name).T
        if path.exists():
            os.replace(path, path.with_name(MEANS_PREV))
        os.replace(tmp, path)

    def load(self, path: Path) -> None:
        """Restore sums and counts from a file written by :meth:`write`."""
        with netCDF4.Dataset(path, "r") as ds:
            if int(ds.n_bins) != self.n_bins:
                raise ValueError(f"{path}: n_bins {ds.n_bins} != {self.n_bins}")
            for name in self.MAP_KEYS + self.FLOW_KEYS + self.DISS_KEYS:
                a = np.array(ds[name][...], dtype=np.float64)
                if ds[name].dimensions[-1] in ("x_bin", "x_rel"):  # (Y, X) on disk
                    a = np.swapaxes(a, -1, -2)
                setattr(self, name, np.ascontiguousarray(a))
            for name in self.SCALARS:
                val = ds[name][...].item()
                setattr(self, name, int(val) if name.startswith("n_") else float(val))
