"""Seeded sensor noise and quantisation, every run of a block at once (6.2).

Each run has its own 64-bit splitmix64 stream, seeded from the run's seed
(:func:`noise_seed`), so a run's noise does not depend on the other runs of its batch. Normal
draws are Box-Muller pairs on two uniforms (:func:`normal_pair`); the logarithm, cosine and
sine come from :mod:`ehadata.vecmath`, so the loops over a block's runs vectorise.
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np

from ehadata import compilation  # noqa: F401  (interleaves the loops compiled below; see ehadata.compilation)
from ehadata import vecmath as vm


def noise_seed(seed) -> int:
    """The 64-bit state of a run's in-loop noise stream, derived from an int or SeedSequence."""
    ss = seed if isinstance(seed, np.random.SeedSequence) else np.random.SeedSequence(int(seed))
    return int(ss.generate_state(1, dtype=np.uint64)[0])


@nb.njit(cache=True, inline="always")
def splitmix64(state):
    """Advance a splitmix64 state; return (new state, uniform in (0, 1))."""
    state = (state + np.uint64(0x9E3779B97F4A7C15)) & np.uint64(0xFFFFFFFFFFFFFFFF)
    z = state
    z = ((z ^ (z >> np.uint64(30))) * np.uint64(0xBF58476D1CE4E5B9)) & np.uint64(0xFFFFFFFFFFFFFFFF)
    z = ((z ^ (z >> np.uint64(27))) * np.uint64(0x94D049BB133111EB)) & np.uint64(0xFFFFFFFFFFFFFFFF)
    z = z ^ (z >> np.uint64(31))
    return state, ((z >> np.uint64(11)) + np.uint64(1)) * (1.0 / 9007199254740993.0)


@nb.njit(cache=True, inline="always")
def normal_pair(state):
    """Two independent standard normal draws: Box-Muller on two splitmix64 uniforms, both
    outputs (``rho cos(2 pi u2)``, then ``rho sin(2 pi u2)``)."""
    state, u1 = splitmix64(state)
    state, u2 = splitmix64(state)
    rho = math.sqrt(-2.0 * vm.log(u1))
    return state, rho * vm.cos_2pi(u2), rho * vm.sin_2pi(u2)


@nb.njit(cache=True, inline="always", error_model="numpy")
def _add_noise(y, sp, l, n0, n1, n2, za, z1, z2):
    """Run ``l``'s draws ``za, z1, z2`` scaled by its noise levels, on its noisy channels."""
    y[0, l] = y[0, l] + sp[0, l] * za if n0 else y[0, l]
    y[1, l] = y[1, l] + sp[1, l] * z1 if n1 else y[1, l]
    y[2, l] = y[2, l] + sp[2, l] * z2 if n2 else y[2, l]


@nb.njit(cache=True, error_model="numpy")
def _draw_one_pair(y, rng, sp):
    """:func:`noise_and_quantise`'s draws for a block in which no run has noise on all three
    channels: one Box-Muller pair per run with noise."""
    for l in range(y.shape[1]):
        n0, n1, n2 = sp[0, l] > 0.0, sp[1, l] > 0.0, sp[2, l] > 0.0
        s1, za, zb = normal_pair(rng[l])
        z1 = zb if n0 else za
        z2 = (0.0 if n1 else zb) if n0 else (zb if n1 else za)
        rng[l] = s1 if n0 or n1 or n2 else rng[l]
        _add_noise(y, sp, l, n0, n1, n2, za, z1, z2)


@nb.njit(cache=True, error_model="numpy")
def _draw_two_pairs(y, rng, sp):
    """:func:`noise_and_quantise`'s draws for a block in which a run has noise on all three
    channels: such runs draw a second pair (the others draw one, as in :func:`_draw_one_pair`)."""
    for l in range(y.shape[1]):
        n0, n1, n2 = sp[0, l] > 0.0, sp[1, l] > 0.0, sp[2, l] > 0.0
        s1, za, zb = normal_pair(rng[l])
        s2, zc, _ = normal_pair(s1)
        z1 = zb if n0 else za
        z2 = (zc if n1 else zb) if n0 else (zb if n1 else za)
        rng[l] = (s2 if n0 and n1 and n2 else s1) if n0 or n1 or n2 else rng[l]
        _add_noise(y, sp, l, n0, n1, n2, za, z1, z2)


@nb.njit(cache=True, error_model="numpy")
def noise_and_quantise(y, rng, sp, draws, three):
    """Add each channel's seeded Gaussian noise and quantise, every run of a block at once.

    ``y`` (3, run) is the measurement, ``rng`` (run,) the runs' stream states, ``sp`` the
    (field, run) sensor array of :meth:`ehadata.sensors.SensorModel.vector`. Per sample, a run
    with noise on k channels draws ceil(k/2) Box-Muller pairs from its own stream, and its
    noisy channels take the pairs' outputs in channel order (cos, sin, then the next pair's
    cos; an unused sin is dropped): the realistic preset's two noisy channels cost one
    logarithm and one square root, not two. ``draws`` says whether any run of the block has
    noise on a channel, ``three`` whether one has it on all three (both fixed for the block).
    """
    nl = y.shape[1]
    if three:
        _draw_two_pairs(y, rng, sp)
    elif draws:
        _draw_one_pair(y, rng, sp)
    for c in range(3):
        for l in range(nl):
            qz = sp[3 + c, l]
            y[c, l] = qz * math.floor(y[c, l] / qz + 0.5) if qz > 0.0 else y[c, l]
