"""Signal chunks encoded by the writer itself, laid out exactly as HDF5's filter pipeline does.

Every stored signal is chunked one run per chunk and filtered by byte shuffle, deflate and
Fletcher-32 (:func:`ehadata.dataset.schema.filters`, the netCDF-4-compatible filters). HDF5
deflates through zlib, whose level 1 is most of a shard's encoding cost (about 17 ms of CPU
per 30 s run recorded at 1 kHz, a third of the run's simulation). :func:`write_signal` instead
runs the same pipeline here and hands the finished chunks to HDF5 with ``write_direct_chunk``:

1. the run's values converted to the storage type and byte-shuffled (byte ``j`` of every
   element, for ``j = 0 .. itemsize - 1``, as HDF5's shuffle filter orders them) in one compiled
   pass (:func:`_shuffle_into`; a little-endian host, as every platform numba supports);
2. deflated into a zlib stream by ISA-L (``isal``, level 1): any inflater reads it, and it
   costs about a seventh of zlib's level 1 for 4 % more bytes;
3. HDF5's Fletcher-32 of that stream appended, little-endian (:func:`fletcher32`).

The dataset keeps its declared filters, so every reader (h5py, netCDF-4, MATLAB) decodes it
as before, and reading verifies the checksums; only the compressed bytes differ from zlib's.
ISA-L gives the same bytes for the same input on every x86-64 CPU with SSE4.2 (its CPU-specific
kernels agree there), so the same runs still give the same shard and the same file.
"""

from __future__ import annotations

import h5py
import numba as nb
import numpy as np
from isal import isal_zlib

from ehadata import compilation  # noqa: F401  (interleaves the loops compiled below; see ehadata.compilation)

#: ISA-L's compression level (0-3; 1 is its fastest level with Huffman tables fitted to the data)
ISAL_LEVEL = 1
#: Words summed at once by :func:`fletcher32` (the weighted block sum stays below 2**57)
_FLETCHER_BLOCK = 1 << 20


@nb.njit(cache=True, error_model="numpy")
def _fletcher32_sums(data, block_words):
    """``(s1, s2 mod 65535)`` of :func:`fletcher32` for a uint8 array: ``s1 = sum w_i``, ``s2 = sum of
    the running s1``, summed ``block_words`` words at a time (so that the sums fit in int64).

    A block's running sums are kept in four independent chains, one per quarter of the block,
    so that the core overlaps them: quarter ``k`` (``q`` words) adds ``q`` times the words of
    the quarters before it to ``s2``.
    """
    n_full = data.size // 2
    s1 = 0
    s2 = 0
    for start in range(0, n_full, block_words):
        stop = min(start + block_words, n_full)
        q = (stop - start) // 4
        a0 = a1 = a2 = a3 = 0
        b0 = b1 = b2 = b3 = 0
        for k in range(start, start + q):
            i = 2 * k
            a0 += (np.int64(data[i]) << 8) | np.int64(data[i + 1])
            b0 += a0
            i += 2 * q
            a1 += (np.int64(data[i]) << 8) | np.int64(data[i + 1])
            b1 += a1
            i += 2 * q
            a2 += (np.int64(data[i]) << 8) | np.int64(data[i + 1])
            b2 += a2
            i += 2 * q
            a3 += (np.int64(data[i]) << 8) | np.int64(data[i + 1])
            b3 += a3
        block = a0 + a1 + a2 + a3
        weighted = b0 + b1 + b2 + b3 + q * (3 * a0 + 2 * a1 + a2)
        for k in range(start + 4 * q, stop):
            block += (np.int64(data[2 * k]) << 8) | np.int64(data[2 * k + 1])
            weighted += block
        s2 = (s2 + weighted + s1 * (stop - start)) % 65535
        s1 += block
    if data.size % 2:  # an odd last byte is the high byte of a last word
        s1 += np.int64(data[data.size - 1]) << 8
        s2 = (s2 + s1) % 65535
    return s1, s2


@nb.njit(cache=True)
def _shuffle_into(values, stored, words, out):
    """``values`` (1-D) converted to the storage type and byte-shuffled into ``out`` (uint8), in one pass
    over the values and one over the bytes.

    ``stored`` is scratch of the storage type and ``values``' size, ``words`` the same memory as
    unsigned integers of the item size; byte ``j`` of element ``i`` (``(words[i] >> 8 j) & 0xff`` on a
    little-endian host) goes to ``out[j * n + i]``, as HDF5's shuffle filter orders them. The
    conversion is the C cast numpy's ``astype`` makes.
    """
    n = values.size
    for i in range(n):
        stored[i] = values[i]
    for j in range(words.itemsize):
        base = j * n
        shift = 8 * j
        for i in range(n):
            out[base + i] = (words[i] >> shift) & 0xFF


def _fletcher32_sums_numpy(data, block_words):
    """:func:`_fletcher32_sums` by numpy: ``s2`` of a block is the dot product of its words with the
    weights ``n, n - 1, .., 1`` (each word is in the running sums from its place to the block's end)."""
    words = data[:data.size - data.size % 2].view(">u2")
    weights = np.arange(min(block_words, words.size), 0, -1, dtype=np.int64)
    s1 = 0
    s2 = 0
    for start in range(0, words.size, block_words):
        block = words[start:start + block_words].astype(np.int64)
        s2 = (s2 + int(np.dot(weights[weights.size - block.size:], block)) + s1 * block.size) % 65535
        s1 += int(block.sum())
    if data.size % 2:
        s1 += int(data[-1]) << 8
        s2 = (s2 + s1) % 65535
    return s1, s2


def fletcher32(data: bytes | np.ndarray, *, block_words: int = _FLETCHER_BLOCK, compiled: bool = True) -> int:
    """HDF5's Fletcher-32 checksum of ``data`` (``H5_checksum_fletcher32``).

    HDF5 sums the big-endian 16-bit words ``w_1 .. w_n`` of the data (an odd last byte is the
    high byte of a last word) with end-around carry, ``s1 = sum w_i`` and ``s2 = sum of the
    running s1``, folded to 16 bits every 360 words. Folding keeps a sum's value modulo 65535
    and never turns a positive sum into 0, so each result is 0 for a zero sum and
    ``(sum - 1) mod 65535 + 1`` otherwise; both come from exact integer sums here
    (:func:`_fletcher32_sums`, ``block_words`` words at a time: any block size in
    ``[1, 2**20]`` gives the same checksum). Returns ``(s2 << 16) | s1``.

    ``compiled=False`` sums with numpy instead (:func:`_fletcher32_sums_numpy`, 2-3 times
    slower): a process that only checks files then never loads numba's compiled code, whose
    start-up (about 0.5-0.9 s of CPU) costs more than checking a file of a few hundred runs.
    """
    b = np.frombuffer(data, np.uint8) if isinstance(data, (bytes, bytearray, memoryview)) else data.view(np.uint8)
    sums = _fletcher32_sums if compiled else _fletcher32_sums_numpy
    s1, s2 = sums(b.reshape(-1), block_words)
    if s1 == 0:
        return 0
    return ((s2 or 65535) << 16) | ((s1 - 1) % 65535 + 1)


def encode_chunk(shuffled: np.ndarray) -> bytes:
    """A chunk as HDF5 stores it: the deflated shuffled bytes, then their Fletcher-32."""
    stream = isal_zlib.compress(shuffled, ISAL_LEVEL)
    return stream + fletcher32(stream).to_bytes(4, "little")


def write_signal(dset: h5py.Dataset, data: np.ndarray) -> None:
    """Write ``data`` (run first, same shape as ``dset``) into ``dset`` chunk by chunk, one run per
    chunk, encoded here (the dataset must be chunked ``(1,) + shape[1:]`` with the schema's
    filters). The values are converted to the dataset's type as ``dset[...] = data`` would.

    Each run is read where it is (a signal is often a strided column of the simulator's records),
    converted and shuffled by :func:`_shuffle_into` into one buffer reused for every run (it
    stays in the core's cache), and deflated and checksummed from there.
    """
    if data.shape != dset.shape or dset.chunks != (1,) + dset.shape[1:]:
        raise ValueError(f"write_signal needs data of the dataset's shape {dset.shape} and one run per chunk; "
                         f"got data {data.shape}, chunks {dset.chunks}")
    rows = data.reshape(data.shape[0], -1)  # a view (strided where data is a column of the records)
    stored = np.empty(rows.shape[1], dset.dtype)
    words = stored.view(f"u{stored.dtype.itemsize}")
    shuffled = np.empty(stored.nbytes, np.uint8)
    zeros = (0,) * (dset.ndim - 1)
    for run in range(rows.shape[0]):
        _shuffle_into(rows[run], stored, words, shuffled)
        dset.id.write_direct_chunk((run,) + zeros, encode_chunk(shuffled), 0)
