"""Self-describing run output: CF-1.11 / SGRID-0.3 netCDF writers (SPEC section 5).

One :class:`RunOutput` per run writes into the case's ``output/`` directory:

``probe.nc``
    The probe's time series, one record per step: ``t`` (float64, strictly
    increasing), ``dt``, unwrapped position ``x, y``, velocity ``vx, vy``, the fluid
    and solid force components ``fluid_fx ... solid_fy`` (all float64).  Buffered in
    memory and written in chunks of ``probe_chunk`` records.
``particles.nc``
    Every particle at the particle interval, as a CF discrete-sampling-geometry
    (featureType "trajectory") in the orthogonal multidimensional layout: dimension
    ``particle`` (the trajectory instance, 0 = probe) with the ``trajectory``
    variable (cf_role "trajectory_id"), one shared time coordinate ``t``; per
    particle ``species`` (0 = A, 1 = B) and ``radius``; per record
    ``x_unwrapped, y_unwrapped`` (float64), wrapped ``x, y`` in [0, L), ``vx, vy`` and
    the particle-stress trace ``stress_trace`` (float32), dims ``(t, particle)``.
``fields.nc`` (FPD only)
    Snapshots of the MAC fields, described with SGRID-0.3: a ``grid`` variable
    (cf_role "grid_topology"), node dims ``(x_node, y_node)``, face (cell centre)
    dims ``(x_center, y_center)`` with ``padding: high`` (the periodic grid holds L
    nodes and L cells a side: the last cell lies beyond the last stored node),
    edge1 = x-faces ``(x_node, y_center)`` holding ``u``, edge2 = y-faces
    ``(x_center, y_node)`` holding ``v``.  Fields (float32, dims ``(t, x_*, y_*)``
    in the code's ``[i, j]`` order): ``u, v, p, sumphi, eta`` (centres), ``eta_node``,
    ``vorticity`` (nodes), ``dissipation`` (1/2 eta Gamma:Gamma with the local
    viscosity; its lattice sum is the power the viscous stress dissipates) and
    ``dissipation_solvent`` (SPEC 5.7: 1/2 eta_s Gamma:Gamma weighted by the fluid
    fraction 1 - sum phi), with the lattice sums ``dissipation_total`` and
    ``dissipation_solvent_total`` per snapshot (float64).
``means.nc``
    The probe-frame accumulators of :class:`ProbeFrameMeans` (sums and sample
    counts, float64), rewritten whole at every :meth:`RunOutput.flush`.

Spatial and temporal coordinates are in lattice units (spacing 1, time
rho l^2/eta_s): ``units = "1"`` with a long_name and comment saying so, and no
``axis`` or ``standard_name`` attribute -- CF reads ``axis = "X"``/``"Y"`` as
longitude/latitude and ``axis = "T"`` as a calendar time, neither of which a
dimensionless lattice coordinate is.

Resume: ``RunOutput(..., start=counts)`` with the dict :meth:`RunOutput.counts`
returned at a checkpoint reopens the files, drops any record beyond those counts (a
crashed run may have written more than its last checkpoint) and continues, so that
the files of a resumed run hold the same values as those of an uninterrupted one.
Call :meth:`flush` (``counts`` does it) before storing the counts.  ``means.nc`` is
replaced atomically and its previous version kept as ``.means.prev.nc``, so the
state that matches the checkpoint survives a crash between flush and checkpoint.

This module runs inside the solver process and may use :mod:`fpd_fv.operators`;
the analysis (:mod:`fpd_fv.analysis`) reads only the files.
"""
from __future__ import annotations

import json
import math
import os
import shutil
import time
from pathlib import Path
from typing import Any, Mapping

import netCDF4
import numpy as np

from . import __version__
from .checkpoint import fsync_dir

__all__ = ["RunOutput", "ProbeFrameMeans", "FILES", "CONVENTIONS", "REFERENCES",
           "default_bins", "minimum_image"]

FILES = {"probe": "probe.nc", "particles": "particles.nc", "fields": "fields.nc",
         "means": "means.nc"}
CONVENTIONS = "CF-1.11"
CONVENTIONS_SGRID = "CF-1.11 SGRID-0.3"
REFERENCES = "Tanaka & Araki, Phys. Rev. Lett. 85, 1338 (2000)"
LATTICE = ("lattice units: spacing l = 1, density rho, solvent viscosity eta_s, "
           "time rho l^2 / eta_s")
_COMP = dict(zlib=True, complevel=4, shuffle=True)
_MEANS_PREV = ".means.prev.nc"


def default_bins(L: int) -> int:
    """Bins a side of the probe-frame particle maps: ``min(L, 256)``.

    One lattice unit per bin up to L = 256 (a_B = 6.4 spans 13 bins), coarser above
    (L = 1024: 4 units, a_p/2.2), so that a map stays <= 256^2 whatever L.  The
    analysis may coarsen by integer factors (the file keeps sums and counts).
    """
    return int(min(L, 256))


def minimum_image(d, L):
    """``d`` folded into [-L/2, L/2) (periodic minimum image), elementwise."""
    d = np.asarray(d, dtype=np.float64)
    return d - L * np.floor(d / L + 0.5)


# ----------------------------------------------------------------------------- helpers


def _attr_value(v):
    """A netCDF-storable attribute value (bools as 0/1, containers as JSON)."""
    if isinstance(v, bool) or isinstance(v, np.bool_):
        return int(v)
    if isinstance(v, (int, float, str, np.integer, np.floating)):
        return v
    if isinstance(v, np.ndarray):
        return v
    if isinstance(v, os.PathLike):
        return os.fspath(v)
    return json.dumps(v, sort_keys=True, default=str)


def _case_json(case) -> str:
    if case is None:
        return "{}"
    d = case.to_dict() if hasattr(case, "to_dict") else case
    return json.dumps(d, sort_keys=True, default=str)


def _case_dict(case) -> dict:
    if case is None:
        return {}
    return case.to_dict() if hasattr(case, "to_dict") else dict(case)


def _var(ds, name, dtype, dims, long_name, units="1", comment=LATTICE, chunks=None,
         **attrs):
    """A compressed variable without _FillValue, with long_name/units/comment."""
    kw = dict(_COMP) if dims else {}
    if chunks is not None and dims:
        kw["chunksizes"] = chunks
    v = ds.createVariable(name, dtype, dims, fill_value=False, **kw)
    v.long_name = long_name
    if units is not None:
        v.units = units
    if comment:
        v.comment = comment
    for k, val in attrs.items():
        v.setncattr(k, _attr_value(val))
    return v


def _time_var(ds, chunk):
    return _var(ds, "t", "f8", ("t",), "simulation time", chunks=(chunk,),
                comment="time since the drag was switched on, in units of rho l^2 / "
                        "eta_s (lattice units); strictly increasing")


def _truncate_records(path: Path, n: int) -> None:
    """Rewrite ``path`` keeping the first ``n`` records of its unlimited dimension
    ``t`` (structure, filters, chunking and attributes unchanged)."""
    tmp = path.with_name(f".{path.name}.truncate.tmp")
    with netCDF4.Dataset(path, "r") as src, netCDF4.Dataset(tmp, "w", format="NETCDF4") as dst:
        src.set_auto_maskandscale(False)
        dst.setncatts({k: src.getncattr(k) for k in src.ncattrs()})
        for name, dim in src.dimensions.items():
            dst.createDimension(name, None if dim.isunlimited() else len(dim))
        for name, var in src.variables.items():
            f = var.filters() or {}
            kw = {}
            if var.dimensions:
                chunking = var.chunking()
                if chunking != "contiguous":
                    kw["chunksizes"] = chunking
                kw.update(zlib=bool(f.get("zlib")), shuffle=bool(f.get("shuffle")))
                if f.get("zlib"):
                    kw["complevel"] = f.get("complevel", 4)
            out = dst.createVariable(name, var.dtype, var.dimensions, fill_value=False, **kw)
            out.setncatts({k: var.getncattr(k) for k in var.ncattrs()})
            if var.dimensions and var.dimensions[0] == "t":
                if n:
                    out[:n] = var[:n]
            else:
                out[...] = var[...]
    os.replace(tmp, path)


class _Records:
    """One netCDF file with an unlimited ``t`` dimension, written in transactions.

    Records are buffered in memory and reach the disk only in :meth:`sync` (at every
    checkpoint and at the end): the file is copied, the new records are appended to
    the copy, and the copy is fsync'ed and moved over the file with ``os.replace``.
    The file on disk is therefore always a complete, closed netCDF file: a process
    killed at any moment (even inside HDF5) leaves the previous version intact, so a
    crash loses at most the records since the last sync.  (Appending to the file in
    place, as HDF5 does, can corrupt the whole file when the writer is killed.)  The
    copy costs O(file size) per sync, about a second a GB, once a checkpoint interval.

    ``start`` None creates the file fresh with ``create(ds)``; an int resumes at that
    record (records beyond it, from a run killed after its last sync, are dropped).
    """

    MAX_PENDING_BYTES = 256 * 2 ** 20  # sync early rather than hold more in memory

    def __init__(self, path: Path, create, attrs: dict, start: int | None):
        self.path = path
        self.pending: list[dict[str, np.ndarray]] = []
        self.pending_bytes = 0
        self._history = None
        if start is None:
            def fresh(ds):
                ds.setncatts({k: _attr_value(v) for k, v in attrs.items()})
                create(ds)

            self._transaction(fresh, fresh=True)
            self.n = 0
            self.last_t = -math.inf
        else:
            if not path.exists():
                raise FileNotFoundError(f"cannot resume: {path} is missing")
            with netCDF4.Dataset(path, "r") as ds:
                have = len(ds.dimensions["t"])
                history = ds.history
                last = float(ds["t"][start - 1]) if 0 < start <= have else -math.inf
            if have < start:
                raise ValueError(f"cannot resume: {path.name} holds {have} records, the "
                                 f"checkpoint expects {start}")
            if have > start:
                _truncate_records(path, start)
            self._history = history + "\n" + _stamp() + f" resumed at record {start}"
            self.n = start
            self.last_t = last

    def check_time(self, t0, t1=None):
        t1 = t0 if t1 is None else t1
        if not t0 > self.last_t:
            raise ValueError(f"{self.path.name}: time {t0!r} does not follow "
                             f"{self.last_t!r} (t must increase strictly)")
        self.last_t = t1

    def add(self, block: dict):
        """Buffer a block of records: ``{variable: array with the records first}``."""
        self.pending.append(block)
        self.pending_bytes += sum(np.asarray(v).nbytes for v in block.values())
        if self.pending_bytes > self.MAX_PENDING_BYTES:
            self.sync()

    @property
    def n_pending(self):
        return sum(len(next(iter(b.values()))) for b in self.pending)

    def sync(self):
        """Append the buffered records to the file in one transaction."""
        if not self.pending and self._history is None:
            return
        blocks, n = self.pending, self.n
        k = sum(len(next(iter(b.values()))) for b in blocks)

        def append(ds):
            if self._history is not None:
                ds.history = self._history
            if not k:
                return
            for name in blocks[0]:
                ds[name][n:n + k] = np.concatenate([np.asarray(b[name]) for b in blocks])

        self._transaction(append)
        self.n = n + k
        self.pending, self.pending_bytes, self._history = [], 0, None

    def _transaction(self, fn, fresh=False):
        tmp = self.path.with_name(f".{self.path.name}.tmp")
        try:
            if fresh:
                ds = netCDF4.Dataset(tmp, "w", format="NETCDF4")
            else:
                shutil.copyfile(self.path, tmp)
                ds = netCDF4.Dataset(tmp, "a")
            try:
                fn(ds)
            finally:
                ds.close()
            fd = os.open(tmp, os.O_RDONLY)
            try:
                os.fsync(fd)
            finally:
                os.close(fd)
            os.replace(tmp, self.path)
        except BaseException:
            try:
                os.unlink(tmp)
            except OSError:
                pass
            raise
        fsync_dir(self.path.parent)

    def close(self):
        self.sync()


def _stamp() -> str:
    return time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())


# ----------------------------------------------------------------------------- means


class ProbeFrameMeans:
    """Time-average accumulators in the probe's frame (SPEC section 5.3-5.7).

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
      ``n_stress`` counts those samples);
    * FPD (``u, v`` given): ``flow_u_sum, flow_v_sum, flow_uu_sum, flow_vv_sum,
      flow_uv_sum`` of the velocity averaged to cell centres (two-point averages);
      with ``eta_c, eta_n, sumphi_c`` also ``dissipation_sum`` (the SPEC 5.7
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
            ds.setncatts({k: _attr_value(v) for k, v in attrs.items()})
            ds.n_bins = nb
            ds.bin_width = self.bin
            ds.createDimension("species", 2)
            ds.createDimension("x_bin", nb)
            ds.createDimension("y_bin", nb)
            ds.createDimension("x_rel", L)
            ds.createDimension("y_rel", L)
            b = -0.5 * L + (np.arange(nb) + 0.5) * self.bin
            c = np.arange(L) - L // 2 + 0.5
            for name, vals, what in (("x_bin", b, "x"), ("y_bin", b, "y")):
                _var(ds, name, "f8", (name,), f"{what} of the bin centre relative to "
                     "the probe (drag along +x)")[:] = vals
            for name, vals, what in (("x_rel", c, "x"), ("y_rel", c, "y")):
                _var(ds, name, "f8", (name,), f"{what} of the lattice cell centre "
                     "relative to the probe (nearest lattice shift, error <= 1/2)")[:] = vals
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
                _var(ds, name, dt, (), ln, comment=cnt if name.startswith("n_") else LATTICE)
                ds[name].assignValue(getattr(self, name))
            maps = {
                "host_count": (("species", "x_bin", "y_bin"),
                               "sum over samples of the number of hosts in the bin"),
                "host_area": (("x_bin", "y_bin"),
                              "sum over samples of the host areas pi a_i^2 in the bin"),
                "gp_sum": (("x_bin", "y_bin"), "sum over samples and hosts in the bin of "
                           "sigma^0_aa sigma^i_aa / (sigma^0_aa)^2"),
                "gp_count": (("x_bin", "y_bin"), "number of terms in gp_sum"),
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
                _var(ds, name, "f8", dims, ln)[:] = getattr(self, name)
            for name, ln in flow.items():
                _var(ds, name, "f8", ("x_rel", "y_rel"), ln)[:] = getattr(self, name)
        if path.exists():
            os.replace(path, path.with_name(_MEANS_PREV))
        os.replace(tmp, path)

    def load(self, path: Path) -> None:
        """Restore sums and counts from a file written by :meth:`write`."""
        with netCDF4.Dataset(path, "r") as ds:
            if int(ds.n_bins) != self.n_bins:
                raise ValueError(f"{path}: n_bins {ds.n_bins} != {self.n_bins}")
            for name in self.MAP_KEYS + self.FLOW_KEYS + self.DISS_KEYS:
                setattr(self, name, np.array(ds[name][...], dtype=np.float64))
            for name in self.SCALARS:
                val = ds[name][...].item()
                setattr(self, name, int(val) if name.startswith("n_") else float(val))


def dissipation_fields(u, v, eta_c, eta_n, sumphi_c, eta_s, eta_p):
    """(solvent, viscous) dissipation densities at cell centres.

    viscous: 1/2 eta Gamma:Gamma with the local eta (``operators.
    dissipation_faces_to_center``; its lattice sum is the power of the viscous
    stress).  solvent (SPEC 5.7): 1/2 eta_s Gamma:Gamma in the fluid, i.e. the same
    stencil with eta replaced by eta_s (1 - sum phi) at centres and nodes (sum phi at
    nodes from eta_n = eta_s + (eta_p - eta_s) sum phi).
    """
    from .operators import dissipation_faces_to_center

    u = np.ascontiguousarray(u, dtype=np.float64)
    v = np.ascontiguousarray(v, dtype=np.float64)
    visc = np.empty_like(u)
    dissipation_faces_to_center(u, v, np.ascontiguousarray(eta_c, dtype=np.float64),
                                np.ascontiguousarray(eta_n, dtype=np.float64), visc)
    if eta_p > eta_s:
        phin = (np.asarray(eta_n, dtype=np.float64) - eta_s) / (eta_p - eta_s)
    else:
        phin = np.zeros_like(u)
    wc = eta_s * np.clip(1.0 - np.asarray(sumphi_c, dtype=np.float64), 0.0, 1.0)
    wn = eta_s * np.clip(1.0 - phin, 0.0, 1.0)
    solv = np.empty_like(u)
    dissipation_faces_to_center(u, v, np.ascontiguousarray(wc), np.ascontiguousarray(wn),
                                solv)
    return solv, visc


# ----------------------------------------------------------------------------- RunOutput


_PROBE_VARS = (
    ("dt", "time step that ended at t"),
    ("x", "probe x position (unwrapped)"),
    ("y", "probe y position (unwrapped)"),
    ("vx", "probe x velocity"),
    ("vy", "probe y velocity"),
    ("fluid_fx", "fluid force on the probe, x component"),
    ("fluid_fy", "fluid force on the probe, y component"),
    ("solid_fx", "solid (potential) force on the probe, x component"),
    ("solid_fy", "solid (potential) force on the probe, y component"),
)


class RunOutput:
    """The writers of one run (see the module docstring for the file layouts).

    Parameters
    ----------
    outdir : directory the files go to (created if missing)
    case : the resolved :class:`fpd_fv.config.Case` (or its ``to_dict()``), stored as
        the JSON attribute ``case``; its ``[fluid] eta_s, eta_p`` set the dissipation
    method : "fpd" or "rd" (RD writes no fields.nc and no flow maps)
    L : box side [lattice units]
    radius : (N,) radii [lattice units], particle 0 the probe
    species : (N,) int8, 0 = A, 1 = B
    F_eff : (Omega'_0/Omega_0) F, stored as an attribute of every file
    extra_attrs : more global attributes (numbers, strings; others as JSON)
    start : None for a fresh run; the :meth:`counts` dict of a checkpoint to resume
    n_bins : bins a side of the probe-frame particle maps (default
        :func:`default_bins`)
    probe_chunk : records buffered (and chunked on disk) in probe.nc
    """

    def __init__(self, outdir, case, method, L, radius, species, F_eff,
                 extra_attrs: Mapping[str, Any] | None = None, start=None, *,
                 n_bins=None, probe_chunk=4096):
        self.outdir = Path(outdir)
        self.outdir.mkdir(parents=True, exist_ok=True)
        if method not in ("fpd", "rd"):
            raise ValueError(f"method must be 'fpd' or 'rd', got {method!r}")
        self.method = method
        self.L = int(L)
        self.radius = np.asarray(radius, dtype=np.float64)
        self.species = np.asarray(species, dtype=np.int8)
        self.N = len(self.radius)
        if self.species.shape != (self.N,):
            raise ValueError("species must have the shape of radius")
        self.F_eff = float(F_eff)
        cd = _case_dict(case)
        fluid = cd.get("fluid", {}) if isinstance(cd, dict) else {}
        self._probe_chunk = int(probe_chunk)
        self._pchunk = int(max(1, min(1024, 2 ** 20 // (8 * max(self.N, 1)))))
        base = {
            "title": "",
            "institution": "fpd_fv simulation",
            "source": f"fpd_fv {__version__}",
            "history": f"{_stamp()} created by fpd_fv {__version__}",
            "references": REFERENCES,
            "comment": LATTICE + "; particle 0 is the probe, dragged along +x",
            "case": _case_json(case),
            "method": method,
            "L": self.L,
            "N": self.N,
            "F_eff": self.F_eff,
            "a_probe": float(self.radius[0]),
        }
        for k, v in (extra_attrs or {}).items():
            if v is not None:
                base[k] = v
        self._base = base
        what = f"({method}, L={self.L}, N={self.N})"
        start = dict(start) if start is not None else None
        s = (lambda key: None if start is None else int(start.get(key, 0)))

        self._probe = _Records(self.outdir / FILES["probe"], self._create_probe,
                               self._attrs(f"fpd_fv probe time series {what}", CONVENTIONS),
                               s("probe"))
        self._buf = {k: [] for k in ("t",) + tuple(n for n, _ in _PROBE_VARS)}
        self._particles = _Records(self.outdir / FILES["particles"], self._create_particles,
                                   self._attrs(f"fpd_fv particle trajectories {what}",
                                               CONVENTIONS, featureType="trajectory"),
                                   s("particles"))
        self._fields = None
        if method == "fpd":
            self._fields = _Records(self.outdir / FILES["fields"], self._create_fields,
                                    self._attrs(f"fpd_fv field snapshots {what}",
                                                CONVENTIONS_SGRID), s("fields"))
        self.means = ProbeFrameMeans(self.L, self.radius, self.species, n_bins,
                                     fluid.get("eta_s", 1.0), fluid.get("eta_p", 50.0))
        self._means_title = f"fpd_fv probe-frame accumulators {what}"
        # samples in means.nc: a flush with nothing new must not rotate means.nc into
        # .means.prev.nc, or the generation matching the previous checkpoint is lost
        self._means_on_disk = None
        if start is not None and int(start.get("means", 0)) > 0:
            self._load_means(int(start["means"]))
        self._closed = False

    def _attrs(self, title, conventions, **more):
        a = dict(self._base, title=title, Conventions=conventions)
        a.update(more)
        return a

    # -- schemas

    def _create_probe(self, ds):
        c = self._probe_chunk
        ds.createDimension("t", None)
        _time_var(ds, c)
        for name, ln in _PROBE_VARS:
            _var(ds, name, "f8", ("t",), ln, chunks=(c,))

    def _create_particles(self, ds):
        N, c = self.N, self._pchunk
        ds.createDimension("t", None)
        ds.createDimension("particle", N)
        _time_var(ds, c)
        tr = _var(ds, "trajectory", "i4", ("particle",),
                  "particle index (0 = probe)", units=None, comment=None,
                  cf_role="trajectory_id")
        tr[:] = np.arange(N, dtype=np.int32)
        sp = ds.createVariable("species", "i1", ("particle",), fill_value=False)
        sp.long_name = "particle species"
        sp.flag_values = np.array([0, 1], dtype=np.int8)
        sp.flag_meanings = "A B"
        sp[:] = self.species
        _var(ds, "radius", "f8", ("particle",), "particle radius")[:] = self.radius
        ch = (c, N)
        co = "t trajectory"
        _var(ds, "x_unwrapped", "f8", ("t", "particle"), "particle x position, "
             "unwrapped (continuous across the periodic boundary)", chunks=ch, coordinates=co)
        _var(ds, "y_unwrapped", "f8", ("t", "particle"), "particle y position, unwrapped",
             chunks=ch, coordinates=co)
        _var(ds, "x", "f4", ("t", "particle"), "particle x position in the box [0, L)",
             chunks=ch, coordinates=co)
        _var(ds, "y", "f4", ("t", "particle"), "particle y position in the box [0, L)",
             chunks=ch, coordinates=co)
        _var(ds, "vx", "f4", ("t", "particle"), "particle x velocity", chunks=ch,
             coordinates=co)
        _var(ds, "vy", "f4", ("t", "particle"), "particle y velocity", chunks=ch,
             coordinates=co)
        _var(ds, "stress_trace", "f4", ("t", "particle"),
             "trace sigma^i_aa of the particle stress 1/2 sum_j F^ij_a R^ij_b",
             chunks=ch, coordinates=co)

    def _create_fields(self, ds):
        L = self.L
        ds.createDimension("t", None)
        for d in ("x_node", "y_node", "x_center", "y_center"):
            ds.createDimension(d, L)
        _time_var(ds, 16)
        g = ds.createVariable("grid", "i4", (), fill_value=False)
        g.long_name = "SGRID topology of the periodic MAC grid"
        g.cf_role = "grid_topology"
        g.topology_dimension = np.int32(2)
        g.node_dimensions = "x_node y_node"
        g.face_dimensions = "x_center: x_node (padding: high) y_center: y_node (padding: high)"
        g.edge1_dimensions = "x_node y_center: y_node (padding: high)"
        g.edge2_dimensions = "x_center: x_node (padding: high) y_node"
        g.node_coordinates = "x_node y_node"
        g.face_coordinates = "x_center y_center"
        g.edge1_coordinates = "x_node y_center"
        g.edge2_coordinates = "x_center y_node"
        g.comment = ("periodic L x L lattice, spacing 1; nodes (i, j), cell centres "
                     "(i+1/2, j+1/2), edge1 = x-faces (i, j+1/2) holding u, edge2 = "
                     "y-faces (i+1/2, j) holding v; arrays [t, i, j] with i along x")
        g.assignValue(0)
        i = np.arange(L, dtype=np.float64)
        for name, vals, what in (("x_node", i, "x of the cell nodes (and x-faces)"),
                                 ("y_node", i, "y of the cell nodes (and y-faces)"),
                                 ("x_center", i + 0.5, "x of the cell centres (and y-faces)"),
                                 ("y_center", i + 0.5, "y of the cell centres (and x-faces)")):
            _var(ds, name, "f8", (name,), what)[:] = vals
        dims = {"face": ("t", "x_center", "y_center"), "node": ("t", "x_node", "y_node"),
                "edge1": ("t", "x_node", "y_center"), "edge2": ("t", "x_center", "y_node")}
        ch = (1, L, L)
        for name, loc, ln in (
                ("u", "edge1", "x velocity on x-faces"),
                ("v", "edge2", "y velocity on y-faces"),
                ("p", "face", "pressure at cell centres"),
                ("sumphi", "face", "sum_i phi_i at cell centres (particle indicator)"),
                ("eta", "face", "viscosity at cell centres"),
                ("eta_node", "node", "viscosity at cell nodes"),
                ("vorticity", "node", "vorticity d_x v - d_y u at cell nodes"),
                ("dissipation", "face", "viscous dissipation density 1/2 eta "
                 "Gamma:Gamma with the local viscosity"),
                ("dissipation_solvent", "face", "solvent dissipation density 1/2 eta_s "
                 "Gamma:Gamma (1 - sum phi) (SPEC 5.7)")):
            _var(ds, name, "f4", dims[loc], ln, chunks=ch, location=loc, grid="grid",
                 mesh="grid")
        _var(ds, "dissipation_total", "f8", ("t",), "lattice sum of dissipation",
             chunks=(16,))
        _var(ds, "dissipation_solvent_total", "f8", ("t",),
             "lattice sum of dissipation_solvent", chunks=(16,))

    # -- records

    def probe(self, t, dt, x, y, vx, vy, fluid_fx, fluid_fy, solid_fx, solid_fy):
        """One probe record (every step); buffered, written in chunks."""
        self._probe.check_time(float(t))
        b = self._buf
        b["t"].append(t); b["dt"].append(dt); b["x"].append(x); b["y"].append(y)
        b["vx"].append(vx); b["vy"].append(vy)
        b["fluid_fx"].append(fluid_fx); b["fluid_fy"].append(fluid_fy)
        b["solid_fx"].append(solid_fx); b["solid_fy"].append(solid_fy)
        if len(b["t"]) >= self._probe_chunk:
            self._write_probe()  # into the pending block list (on disk at the next sync)

    def _write_probe(self):
        b = self._buf
        if not b["t"]:
            return
        self._probe.add({name: np.asarray(vals, dtype=np.float64) for name, vals in b.items()})
        for vals in b.values():
            vals.clear()

    def particles(self, t, pos_unwrapped, vel, stress_trace):
        """One record of every particle: pos_unwrapped (N, 2), vel (N, 2),
        stress_trace (N,)."""
        rec = self._particles
        rec.check_time(float(t))
        pos = np.asarray(pos_unwrapped, dtype=np.float64).reshape(self.N, 2)
        vel = np.asarray(vel, dtype=np.float64).reshape(self.N, 2)
        w = np.mod(pos, self.L).astype(np.float32)
        w[w >= self.L] = 0.0  # float32 rounding of L - tiny
        f4 = np.float32
        rec.add({"t": np.array([t], dtype=np.float64),
                 "x_unwrapped": pos[None, :, 0].copy(), "y_unwrapped": pos[None, :, 1].copy(),
                 "x": w[None, :, 0].copy(), "y": w[None, :, 1].copy(),
                 "vx": vel[None, :, 0].astype(f4), "vy": vel[None, :, 1].astype(f4),
                 "stress_trace": np.asarray(stress_trace, dtype=np.float64)[None, :].astype(f4)})

    def fields(self, t, u, v, p, sumphi_c, eta_c, eta_n):
        """One FPD snapshot of the (L, L) MAC fields (u on x-faces, v on y-faces,
        p, sumphi_c, eta_c at centres, eta_n at nodes); adds vorticity and the
        dissipation densities."""
        if self._fields is None:
            raise RuntimeError("fields(): RD runs have no fluid fields")
        from .operators import vorticity_faces_to_node

        rec = self._fields
        rec.check_time(float(t))
        u = np.ascontiguousarray(u, dtype=np.float64)
        v = np.ascontiguousarray(v, dtype=np.float64)
        w = np.empty_like(u)
        vorticity_faces_to_node(u, v, w)
        d_solv, d_visc = dissipation_fields(u, v, eta_c, eta_n, sumphi_c,
                                            self.means.eta_s, self.means.eta_p)
        block = {"t": np.array([t], dtype=np.float64)}
        for name, a in (("u", u), ("v", v), ("p", p), ("sumphi", sumphi_c), ("eta", eta_c),
                        ("eta_node", eta_n), ("vorticity", w), ("dissipation", d_visc),
                        ("dissipation_solvent", d_solv)):
            block[name] = np.asarray(a, dtype=np.float32)[None].copy()
        block["dissipation_total"] = np.array([float(d_visc.sum())])
        block["dissipation_solvent_total"] = np.array([float(d_solv.sum())])
        rec.add(block)

    # -- bookkeeping

    def _load_means(self, n):
        path = self.outdir / FILES["means"]
        for p in (path, self.outdir / _MEANS_PREV):
            if p.exists():
                with netCDF4.Dataset(p, "r") as ds:
                    have = int(ds["n_samples"][...])
                if have == n:
                    self.means.load(p)
                    if p == path:
                        self._means_on_disk = n
                    return
        raise ValueError(f"cannot resume: no means file in {self.outdir} holds {n} samples")

    def flush(self):
        """Write everything recorded so far; afterwards the files are complete and
        readable (means.nc replaced atomically)."""
        self._write_probe()
        for rec in (self._probe, self._particles, self._fields):
            if rec is not None:
                rec.sync()
        if self.means.n_samples != self._means_on_disk:
            self.means.write(self.outdir / FILES["means"],
                             self._attrs(self._means_title, CONVENTIONS))
            self._means_on_disk = self.means.n_samples

    def counts(self) -> dict:
        """Records on disk per file (flushes first): keys probe, particles, fields,
        means (samples); pass as ``start=`` to resume."""
        self.flush()
        return {"probe": self._probe.n, "particles": self._particles.n,
                "fields": self._fields.n if self._fields is not None else 0,
                "means": self.means.n_samples}

    def close(self):
        """Flush and close every file (idempotent)."""
        if self._closed:
            return
        try:
            self.flush()
        finally:
            for rec in (self._probe, self._particles, self._fields):
                if rec is not None:
                    rec.close()
            self._closed = True

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
        return False
