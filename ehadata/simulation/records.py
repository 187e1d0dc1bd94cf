"""The records of a batch: the buffered per-block records, the ground truth, the output arrays.

Every sample that is recorded is first written to a block's buffer ``buf`` (row, record,
run), rows ``R_*``: the true states, the measurements, the command, the reference, the
ground-truth magnitudes and active flags, then the controller's log; every :data:`CHUNK`
records the buffer is copied to the output arrays run by run (:func:`flush_records`), each
run to its row of the batch's result. The output arrays are allocated by
:func:`record_array`.
"""

from __future__ import annotations

import mmap

import numba as nb
import numpy as np

from ehadata import compilation  # noqa: F401  (interleaves the loops compiled below; see ehadata.compilation)
from ehadata.faults import (ACTIVE_FRACTION, FT_END, FT_KIND, FT_ONSET, FT_P0, FT_STEADY, KIND_LEAKAGE, KIND_LOE,
                            KIND_SENSOR)
from ehadata.plant import fault_row

#: Records buffered per block before they are copied out run by run (rows: x, y, u, reference,
#: truth magnitudes, truth active flags, then the controller's log).
CHUNK = 64
R_X, R_Y, R_U, R_REF, R_MAG, R_ACT, R_LOG = 0, 3, 6, 7, 8, 14, 20


@nb.njit(cache=True, inline="always")
def record_truth(t, ft_all, r, nf, sf, lane, buf, jj):
    """Ground truth of run ``r`` at ``t`` (docs/model.md §3.4): per-component magnitude and active flag,
    written to rows ``R_MAG`` and ``R_ACT`` of the record buffer at record ``jj``, column ``lane``."""
    for c in range(6):
        buf[R_MAG + c, jj, lane] = 0.0
        buf[R_ACT + c, jj, lane] = 0.0
    nu_t = 1.0
    for i in range(nf):
        kind = ft_all[r, i, FT_KIND]
        present = t >= ft_all[r, i, FT_ONSET] and t < ft_all[r, i, FT_END]
        if kind == KIND_SENSOR:
            c = 3 + int(ft_all[r, i, FT_P0])
            m = sf[lane, i]
            buf[R_MAG + c, jj, lane] += m
        elif kind == KIND_LEAKAGE or kind == KIND_LOE:
            ct_i, nu_i, _ = fault_row(t, t, kind, ft_all[r, i, FT_ONSET], ft_all[r, i, FT_END], ft_all[r, i, FT_P0],
                                      ft_all[r, i, FT_P0 + 1])
            if kind == KIND_LEAKAGE:
                c = 0
                m = ct_i
                buf[R_MAG + c, jj, lane] += m
            else:
                c = 1
                nu_t *= nu_i
                m = 1.0 - nu_i
        else:
            c = 2
            m = ft_all[r, i, FT_P0] if present else 0.0
            buf[R_MAG + c, jj, lane] += m
        steady = ft_all[r, i, FT_STEADY]
        if present and steady != 0.0 and abs(m) > ACTIVE_FRACTION * abs(steady):
            buf[R_ACT + c, jj, lane] = 1.0
    buf[R_MAG + 1, jj, lane] = 1.0 - nu_t


@nb.njit(cache=True)
def flush_records(buf, count, j0, b0, row, last_rec, n_faults, rec):
    """Copy the block's ``count`` buffered records (records ``j0...``) of runs ``b0...`` to the
    :class:`~ehadata.simulation.batch.Records` ``rec`` (its arrays taken out of the tuple before
    the loops: an array read from a tuple inside a loop costs a reference count per use), each run to its row ``row[b0 + l]`` and up
    to its last recorded sample ``last_rec[l]`` (a diverged run's later records stay NaN). The
    ground truth of a run without faults (``n_faults``) is zero throughout: it is neither
    buffered nor copied, as the outputs are zero-filled (:func:`record_array`)."""
    state, measured, command, reference, mag, act, log = (rec.state, rec.measured, rec.command, rec.reference,
                                                          rec.truth_magnitude, rec.truth_active, rec.log)
    n_log = log.shape[2]
    for l in range(buf.shape[2]):
        r = row[b0 + l]
        n = min(count, last_rec[l] - j0 + 1)
        faulty = n_faults[b0 + l] > 0
        for jj in range(n):
            j = j0 + jj
            for c in range(3):
                state[r, j, c] = buf[R_X + c, jj, l]
                measured[r, j, c] = buf[R_Y + c, jj, l]
            command[r, j] = buf[R_U, jj, l]
            reference[r, j] = buf[R_REF, jj, l]
            if faulty:
                for c in range(6):
                    mag[r, j, c] = buf[R_MAG + c, jj, l]
                    act[r, j, c] = np.int8(buf[R_ACT + c, jj, l])
            for c in range(n_log):
                log[r, j, c] = buf[R_LOG + c, jj, l]


#: Linux's madvise advice that write-faults a range in (not in Python's mmap module)
_MADV_POPULATE_WRITE = 23


def record_array(shape, dtype=np.float64, populate=True) -> np.ndarray:
    """A zero-filled record array on pages the kernel will not back by transparent huge pages,
    faulted in by the kernel in one pass if ``populate``.

    NumPy asks for huge pages on large arrays; on a kernel whose THP defragmentation is set to
    ``madvise`` (a common default) each first touch may then stall on memory compaction. An
    anonymous mapping with ``MADV_NOHUGEPAGE`` costs the plain page faults, and as every page of
    a record array is written, ``MADV_POPULATE_WRITE`` (Linux 5.14) faults them all in at once.
    Older kernels refuse the advice and fault the pages in on first touch. The ground-truth
    arrays of a batch with fault-free runs are not populated: those runs' rows are never
    written (their truth is zero), so their pages are never allocated, and the faulty runs'
    rows fault in as written. docs/performance.md gives the measured costs.
    """
    size = int(np.prod(shape)) * np.dtype(dtype).itemsize
    if size < 1 << 22 or not hasattr(mmap, "MADV_NOHUGEPAGE"):
        return np.zeros(shape, dtype)
    buf = mmap.mmap(-1, size)
    buf.madvise(mmap.MADV_NOHUGEPAGE)
    try:
        if populate:
            buf.madvise(_MADV_POPULATE_WRITE)
    except OSError:
        pass
    return np.frombuffer(buf, dtype).reshape(shape)


class RecordPool:
    """Record arrays reused from one :func:`~ehadata.simulation.simulate` call to the next.

    A batch's record arrays are a few MB a run; on fresh pages every first write is a page fault
    (3-5 ms of system time per 30 s run recorded at 1 kHz). A pool keeps one buffer per record
    kind and hands out its first rows, so a process that simulates batch after batch (a
    generator's worker) faults its pages in once. Rows are zero-filled like a fresh array,
    except for the kinds the loop writes in full (``zeroed=False``: every record of every run,
    NaN after a divergence). A buffer is replaced only when a batch needs more runs, other
    records per run or another type, so the memory is that of the largest batch, whatever the
    number of batches.

    The arrays of a result simulated with a pool (its ``signals``) are views of the pool's
    buffers: the next call with the same pool overwrites them. Use a pool only where each
    result is consumed before the next batch is simulated.
    """

    def __init__(self) -> None:
        self._buffers: dict[str, np.ndarray] = {}

    def array(self, kind: str, shape, dtype=np.float64, populate=True, zeroed=True) -> np.ndarray:
        """An array of ``shape`` for the records ``kind`` (as :func:`record_array`), zero-filled if
        ``zeroed`` or new."""
        dtype = np.dtype(dtype)
        buf = self._buffers.get(kind)
        if buf is not None and buf.dtype == dtype and buf.shape[1:] == tuple(shape[1:]) and buf.shape[0] >= shape[0]:
            rows = buf[:shape[0]]
            if zeroed:
                rows.fill(0)
            return rows
        self._buffers.pop(kind, None)  # released before its replacement is allocated
        buf = record_array(shape, dtype, populate)
        self._buffers[kind] = buf
        return buf

    def clear(self) -> None:
        """Release every buffer."""
        self._buffers.clear()
