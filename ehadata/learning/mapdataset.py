"""A map-style dataset over an exported window file, for PyTorch-style data loaders.

:class:`WindowDataset` follows the protocol of ``torch.utils.data.Dataset`` (``__len__``
and ``__getitem__``) without depending on torch::

    from ehadata.learning import WindowDataset
    train = WindowDataset("w.nc", split="train")
    x, y = train[0]                      # x: (channel, sample) float32, y: int64 class index
    loader = torch.utils.data.DataLoader(train, batch_size=64, shuffle=True, num_workers=2)

The windows ``X`` stay on disk and are read one at a time; only the per-window labels of
the selected windows are held in memory (a few bytes per window). The file is opened on
first access in each process: a data-loader worker (forked or spawned) opens its own
handle, never one inherited from its parent, and the object pickles without it.
"""

from __future__ import annotations

import os
from pathlib import Path

import h5py
import numpy as np

from ehadata.errors import ConfigError, DatasetError, bad_value

#: Targets :class:`WindowDataset` can return as ``y`` besides the truth sizes.
TARGETS = ("label", "run_class", "fault_active", "active_fraction", "time_since_onset_s")


def _text(values) -> np.ndarray:
    a = np.asarray(values)
    if a.ndim == 2:          # netCDF character array (n, strlen)
        a = a.view(f"S{a.shape[1]}").reshape(a.shape[0])
    return np.array([v.decode("utf-8").rstrip("\x00") if isinstance(v, bytes) else str(v) for v in a], dtype=object)


class WindowDataset:
    """The windows of an exported file (``ehadata windows``) as ``(x, y)`` pairs.

    Parameters
    ----------
    path : path
        A file written by :func:`ehadata.learning.export_windows`.
    split : str or sequence of str, optional
        Only windows of runs of these splits (default all).
    target : str, default "label"
        The per-window variable returned as ``y``: one of :data:`TARGETS` or a ``truth_*``
        variable of the file (regression on the true fault size).
    return_group : bool, default False
        Return ``(x, y, group)``, ``group`` the source run index.

    Attributes
    ----------
    path : Path
    index : ndarray of int64
        Rows of the file's ``window`` dimension, in order.
    targets : ndarray
        ``y`` of every selected window.
    groups : ndarray of int64
        Run index of every selected window.
    classes : tuple of str
        ``classes[y]`` with the class targets.
    channels : tuple of str
    """

    def __init__(self, path, *, split=None, target: str = "label", return_group: bool = False) -> None:
        self.path = Path(path)
        self.target = target
        self.return_group = return_group
        if not self.path.exists():
            raise DatasetError(f"{self.path} does not exist")
        try:
            with h5py.File(self.path, "r") as f:
                names = set(f.keys())
                if "X" not in names or "label" not in names:
                    raise DatasetError(f"{self.path} is not a window file of ehadata (no X/label variables)")
                allowed = list(TARGETS) + sorted(n for n in names if n.startswith("truth_"))
                if target not in allowed:
                    raise bad_value("target", f"one of {', '.join(allowed)}", target)
                split_all = _text(f["split"][()])
                keep = np.ones(split_all.shape[0], bool)
                if split is not None:
                    wanted = [split] if isinstance(split, str) else list(split)
                    present = sorted(set(split_all.tolist()))
                    if not wanted or any(s not in present for s in wanted):
                        raise bad_value("split", f"splits present in the file ({', '.join(present)})", split)
                    keep = np.isin(split_all, wanted)
                self.index = np.flatnonzero(keep).astype(np.int64)
                self.targets = f[target][()][self.index]
                self.groups = f["run"][()][self.index].astype(np.int64)
                self.classes = tuple(_text(f["class_name"][()]).tolist())
                self.channels = tuple(_text(f["channel"][()]).tolist())
        except OSError as exc:
            raise DatasetError(f"{self.path} is not a readable netCDF-4/HDF5 file ({exc})") from None
        if self.targets.dtype.kind in "iu":
            self.targets = self.targets.astype(np.int64)
        self._file = None
        self._pid = None

    def __len__(self) -> int:
        return int(self.index.shape[0])

    def _x(self):
        if self._file is None or self._pid != os.getpid():
            self._file = h5py.File(self.path, "r")      # one handle per process
            self._pid = os.getpid()
        return self._file["X"]

    def __getitem__(self, i):
        """``(x, y)`` or ``(x, y, group)`` of window ``i``; ``x`` is ``(channel, sample)`` float32."""
        if isinstance(i, (bool, np.bool_)) or not isinstance(i, (int, np.integer)):
            raise ConfigError(f"WindowDataset index must be an integer; got {i!r}")
        n = len(self)
        if not -n <= i < n:
            raise IndexError(f"window {i} out of range for {n} windows")
        i = int(i) % n
        x = np.asarray(self._x()[int(self.index[i])], dtype=np.float32)
        y = self.targets[i]
        return (x, y, self.groups[i]) if self.return_group else (x, y)

    def close(self) -> None:
        """Close this process's file handle (reopened on the next access)."""
        if self._file is not None and self._pid == os.getpid():
            self._file.close()
        self._file = None
        self._pid = None

    def __getstate__(self) -> dict:
        state = self.__dict__.copy()
        state["_file"] = None
        state["_pid"] = None
        return state

    def __repr__(self) -> str:
        return f"<WindowDataset {self.path.name}: {len(self)} windows, target {self.target!r}>"


__all__ = ["TARGETS", "WindowDataset"]
