"""Dynamics methods behind one interface, in a registry.

Every method is a subclass of :class:`fpd_fv.methods.base.Method` (the whole contract:
construction, ``step``, ``max_dt``, checkpoint state, what it records, its summary
entries and its own case checks).  The run loop (:mod:`fpd_fv.simulation`), the output
and the summary only talk to that interface; none of them asks which method it is.

:data:`REGISTRY` names each method's class as ``"module:Class"``; the classes are
imported on first use (:func:`get_method`), so the schema (:mod:`fpd_fv.config`) can
take the method names from here without loading Numba.  Adding a method: write
``methods/NAME.py`` with a ``Method`` subclass and add one line here.
"""
from __future__ import annotations

import importlib

__all__ = ["REGISTRY", "METHODS", "get_method"]

#: method name (``[method] name`` of case.toml) -> "module:Class"
REGISTRY = {
    "fpd": "fpd_fv.methods.fpd:FPD",
    "rd": "fpd_fv.methods.rd:RD",
}

#: the method names, in the order of the registry (the schema's choices)
METHODS = tuple(REGISTRY)


def get_method(name: str):
    """The :class:`~fpd_fv.methods.base.Method` subclass registered as ``name``
    (KeyError for a name that is not registered)."""
    module, cls = REGISTRY[name].split(":")
    return getattr(importlib.import_module(module), cls)
