"""Analysis of fpd_fv output: plain numpy/xarray, never imports the solver."""
from .drag import DragResult, drag_coefficient  # noqa: F401
