"""Shard chunks encoded by ehadata: HDF5's Fletcher-32 exactly, values read back exactly, checksums verified."""

from __future__ import annotations

import zlib

import numpy as np
import pytest

from ehadata.dataset.chunks import _shuffle_into, encode_chunk, fletcher32, write_signal
from ehadata.dataset.schema import filters, open_file


def _hdf5_chunks(arrays):
    """Each array as one chunk written by HDF5's own pipeline: (deflated body, stored checksum)."""
    f = open_file("pipeline", "w", driver="core", backing_store=False)
    out = []
    for i, a in enumerate(arrays):
        dset = f.create_dataset(f"a{i}", data=a, chunks=a.shape, **filters())
        _, chunk = dset.id.read_direct_chunk((0,) * a.ndim)
        out.append((chunk[:-4], int.from_bytes(chunk[-4:], "little")))
    f.close()
    return out


def test_fletcher32_is_hdf5s():
    rng = np.random.default_rng(3)
    arrays = [np.zeros((1, 700), np.float32), np.ones((1, 1), np.int8), np.full((1, 5, 6), -1, np.int8)]
    arrays += [(rng.standard_normal((1, int(rng.integers(1, 9000)))) * 10.0 ** rng.uniform(-4, 4)).astype(np.float32)
               for _ in range(60)]
    arrays += [rng.integers(-128, 127, (1, int(rng.integers(1, 999))), dtype=np.int8) for _ in range(20)]  # odd lengths
    for body, stored in _hdf5_chunks(arrays):
        assert fletcher32(body) == stored and fletcher32(body, compiled=False) == stored


def test_fletcher32_known_values():
    assert fletcher32(b"") == 0
    assert fletcher32(b"\x00\x00\x00") == 0
    # words 0x0102, 0x0300 (odd byte padded): s1 = 0x0402, s2 = 0x0102 + 0x0402
    assert fletcher32(b"\x01\x02\x03") == (0x0504 << 16) | 0x0402
    # a positive multiple of 65535 folds to 0xffff, never to 0
    assert fletcher32(b"\xff\xff") == 0xFFFF_FFFF


def _fletcher32_by_definition(data: bytes) -> int:
    """HDF5's Fletcher-32 word by word, with its folds every 360 words (H5checksum.c)."""
    if len(data) % 2:
        data += b"\x00"
    s1 = s2 = 0
    words = [(data[i] << 8) | data[i + 1] for i in range(0, len(data), 2)]
    for start in range(0, len(words), 360):
        for w in words[start:start + 360]:
            s1 += w
            s2 += s1
        s1 = (s1 & 0xFFFF) + (s1 >> 16)
        s2 = (s2 & 0xFFFF) + (s2 >> 16)
    s1 = (s1 & 0xFFFF) + (s1 >> 16)
    s2 = (s2 & 0xFFFF) + (s2 >> 16)
    return (s2 << 16) | s1


def test_fletcher32_any_length_and_block_size():
    # the four chains of a block, their remainder words and an odd last byte, for any block size
    rng = np.random.default_rng(5)
    for size in list(range(0, 40)) + [721, 1440, 4097]:
        data = rng.integers(0, 256, size, dtype=np.uint8).tobytes()
        expected = _fletcher32_by_definition(data)
        for block_words in (1, 2, 3, 4, 7, 9, 361, 1 << 20):
            for compiled in (True, False):
                assert fletcher32(data, block_words=block_words, compiled=compiled) == expected, (size, block_words)
    saturated = b"\xff" * 100_001  # the largest words: the sums stay exact
    assert fletcher32(saturated) == fletcher32(saturated, compiled=False) == _fletcher32_by_definition(saturated)


@pytest.mark.parametrize("source, storage", [(np.float64, np.float32), (np.float64, np.float64),
                                             (np.float32, np.float32), (np.int8, np.int8)])
def test_compiled_shuffle_is_numpys_astype_and_transpose(source, storage):
    rng = np.random.default_rng(7)
    with np.errstate(over="ignore"):
        if source == np.int8:
            values = rng.integers(-128, 128, 3001).astype(np.int8)
        else:
            values = (rng.standard_normal(3001) * 10.0 ** rng.uniform(-45, 45, 3001)).astype(source)
            values[:6] = [np.nan, np.inf, -np.inf, -0.0, 1e-310, 3.5e38]  # subnormal, beyond float32's range
        stored = np.empty(values.size, storage)
        out = np.empty(stored.nbytes, np.uint8)
        expected = values.astype(storage).view(np.uint8).reshape(-1, stored.itemsize).T.tobytes()
    _shuffle_into(values, stored, stored.view(f"u{stored.itemsize}"), out)
    assert out.tobytes() == expected


def test_encoded_chunk_inflates_to_the_shuffled_bytes():
    values = np.linspace(-1.0, 1.0, 3001).astype(np.float32)
    shuffled = values.view(np.uint8).reshape(-1, 4).T.copy()
    chunk = encode_chunk(shuffled)
    assert zlib.decompress(chunk[:-4]) == shuffled.tobytes()
    assert int.from_bytes(chunk[-4:], "little") == fletcher32(chunk[:-4])


@pytest.mark.parametrize("shape", [(4, 1000), (3, 257, 6)])
def test_write_signal_reads_back_as_a_plain_write(shape):
    rng = np.random.default_rng(len(shape))
    data = rng.standard_normal(shape) * 1e5
    data[1, 10:] = np.nan                      # a diverged run
    flags = (rng.random(shape) < 0.3).astype(np.int8)
    f = open_file("signals", "w", driver="core", backing_store=False)
    ours = {}
    for name, values, dtype in (("x", data, np.float32), ("flags", flags, np.int8)):
        plain = f.create_dataset(f"plain_{name}", shape=shape, dtype=dtype, chunks=(1,) + shape[1:], **filters())
        plain[...] = values.astype(dtype)
        ours[name] = f.create_dataset(name, shape=shape, dtype=dtype, chunks=(1,) + shape[1:], **filters())
        write_signal(ours[name], values)
        np.testing.assert_array_equal(ours[name][()], plain[()])
        assert ours[name].fletcher32 and ours[name].shuffle and ours[name].compression == "gzip"
    f.close()


def test_a_damaged_chunk_fails_its_checksum():
    f = open_file("damaged", "w", driver="core", backing_store=False)
    dset = f.create_dataset("x", shape=(2, 500), dtype=np.float32, chunks=(1, 500), **filters())
    write_signal(dset, np.arange(1000.0).reshape(2, 500))
    _, chunk = dset.id.read_direct_chunk((1, 0))
    damaged = bytearray(chunk)
    damaged[-1] ^= 0x10                        # the stored checksum: the data inflate, the check fails
    dset.id.write_direct_chunk((1, 0), bytes(damaged), 0)
    np.testing.assert_array_equal(dset[0], np.arange(500.0))
    with pytest.raises(OSError):
        dset[1]
    f.close()


def test_write_signal_refuses_other_chunking():
    f = open_file("chunking", "w", driver="core", backing_store=False)
    dset = f.create_dataset("x", shape=(4, 100), dtype=np.float32, chunks=(2, 100), **filters())
    with pytest.raises(ValueError, match="one run per chunk"):
        write_signal(dset, np.zeros((4, 100)))
    f.close()


def _hdf5_fletcher32_loop(data: bytes) -> int:
    """HDF5's H5_checksum_fletcher32, transcribed: 360-word blocks with end-around carry."""
    s1 = s2 = 0
    words = len(data) // 2
    i = 0
    while words:
        block = min(words, 360)
        words -= block
        for _ in range(block):
            s1 += (data[i] << 8) | data[i + 1]
            s2 += s1
            i += 2
        s1, s2 = (s1 & 0xFFFF) + (s1 >> 16), (s2 & 0xFFFF) + (s2 >> 16)
    if len(data) % 2:
        s1 += data[-1] << 8
        s2 += s1
        s1, s2 = (s1 & 0xFFFF) + (s1 >> 16), (s2 & 0xFFFF) + (s2 >> 16)
    s1, s2 = (s1 & 0xFFFF) + (s1 >> 16), (s2 & 0xFFFF) + (s2 >> 16)
    return (s2 << 16) | s1


def test_fletcher32_over_several_blocks_equals_hdf5s_loop():
    rng = np.random.default_rng(5)
    for k in range(60):
        data = rng.integers(0, 256, int(rng.integers(0, 5000)), dtype=np.uint8)
        if k % 5 == 0:
            data[:] = 255
        if k % 7 == 0:
            data[: data.size // 2] = 0
        expected = _hdf5_fletcher32_loop(data.tobytes())
        assert fletcher32(data.tobytes(), block_words=1000) == expected  # several summation blocks
        assert fletcher32(data) == expected
