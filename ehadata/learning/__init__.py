"""Data shaped for learning: labelled fixed-length windows with run-grouped splits.

* :func:`window_arrays` -- numpy ``X, y, groups, split`` (and every other label) in memory;
* :func:`windows` -- the same as an ``xarray.Dataset``;
* :func:`export_windows` (``ehadata windows FILE -o OUT.nc``) -- streamed into a netCDF-4
  file, run block by run block;
* :class:`WindowDataset` -- a map-style (PyTorch-protocol) dataset over an exported file,
  reading windows from disk on demand.

Windows, labels, splits and the divergence rule are defined in
:mod:`ehadata.learning.windows`; the file's variables in :mod:`ehadata.learning.netcdf`.
"""

from ehadata.learning.mapdataset import TARGETS, WindowDataset
from ehadata.learning.netcdf import ExportSummary, export_windows, to_xarray
from ehadata.learning.windows import (DEFAULT_GROUPS, LABEL_RULES, WindowArrays, WindowLayout, WindowPlan, WindowSpec,
                                      plan_windows, take_windows, window_arrays, window_starts, windows)

__all__ = ["DEFAULT_GROUPS", "ExportSummary", "LABEL_RULES", "TARGETS", "WindowArrays", "WindowDataset", "WindowLayout",
           "WindowPlan", "WindowSpec", "export_windows", "plan_windows", "take_windows", "to_xarray", "window_arrays",
           "window_starts", "windows"]
