"""The second-order exact differentiator (SOED, Levant) of chapter 4 (4.11)-(4.12).

Driven by the measured position ``psi1``, its state ``chi = (chi0, chi1, chi2)`` tracks the
position, velocity and acceleration::

    w0 = -a1 |chi0 - psi1|^(2/3) sgn(chi0 - psi1) + chi1,     chi0' = w0          (4.11)
    w1 = -a2 |chi1 - w0|^(1/2) sgn(chi1 - w0) + chi2,         chi1' = w1          RES-6
    chi2' = -a3 sgn(chi2 - w1)                                                    (4.12)

with the gains of [DEF-7], ``(a1, a2, a3) = (3 L^(1/3), 1.5 L^(1/2), 1.1 L)`` for a bound L
on the third derivative of the position (:func:`soed_gains`). It is integrated by explicit
Euler sub-steps with the measurement held over the controller sample
(:func:`soed_substep`); the chapter-4 front end (:mod:`ehadata.observers.tde`) runs it on a
block of runs.
"""

from __future__ import annotations

import math

import numba as nb

from ehadata import compilation  # noqa: F401  (interleaves the loops compiled below; see ehadata.compilation)
from ehadata import vecmath as vm


def soed_gains(lipschitz_m_s3: float) -> tuple[float, float, float]:
    """``(a1, a2, a3) = (3 L^(1/3), 1.5 L^(1/2), 1.1 L)`` [DEF-7] for the bound ``L`` [m/s^3]."""
    L = lipschitz_m_s3
    return 3.0 * L ** (1.0 / 3.0), 1.5 * math.sqrt(L), 1.1 * L


@nb.njit(cache=True, inline="always", error_model="numpy")
def soed_substep(tau, a1, a2, a3, psi1, c0, c1, c2):
    """One Euler sub-step of length ``tau`` of the SOED (4.11)-(4.12) from ``chi = (c0, c1, c2)``
    towards the measured position ``psi1``; returns the new ``chi``.

    Scalars only: an inlined helper that takes arrays adds reference counting to the loops
    over runs (and stops their vectorisation)."""
    d0 = c0 - psi1
    w0 = -a1 * vm.signed_pow_two_thirds(d0) + c1                   # (4.11), |d|^(2/3) sgn d
    d1 = c1 - w0
    w1 = -a2 * math.copysign(math.sqrt(abs(d1)), d1) + c2          # RES-6: exponent 1/2
    d2 = c2 - w1
    return c0 + tau * w0, c1 + tau * w1, c2 + tau * (-a3 * (1.0 if d2 > 0.0 else (-1.0 if d2 < 0.0 else 0.0)))
