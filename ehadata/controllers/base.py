"""The controller contract shared by every scheme (chapters 4-6 and user-written ones).

A controller is a frozen dataclass of gains plus a compiled *step kernel*. The simulator
owns the loop; the controller owns nothing mutable. Its state is a flat float vector that
is created by :meth:`Controller.initial_state`, passed in at every sample and returned
updated (in place, for speed, inside the compiled loop; :meth:`Controller.step` offers the
same thing as a pure, batched function).

The kernel is a ``numba.njit`` function with this exact signature::

    u = kernel(t, y, ref, x_true, u_prev, params, state, log)

``t``
    sample time [s];
``y`` (3,)
    measured position [m], velocity [m/s], load pressure [Pa] (possibly faulty; a scheme
    without a velocity sensor must not use ``y[1]``);
``ref`` (4,)
    reference position and its first three derivatives;
``x_true`` (4,)
    true position, velocity, load pressure and acceleration, for debugging modes only
    (the "ideal derivative" option) — a real scheme must not read it;
``u_prev``
    the command applied over the previous sample (after saturation) [V];
``params`` (P,)
    from :meth:`Controller.parameters`;
``state`` (S,)
    updated in place;
``log`` (L,)
    written in place with the values of :attr:`Controller.signals`, in order.

It returns the unsaturated valve command [V]; the simulator saturates it. Every array is a
C-contiguous float64 vector (:data:`KERNEL_SIGNATURE`); the simulator compiles the kernel for
that signature and calls it through a function pointer, so that one compiled (and cached)
simulation loop serves every controller, including user-written ones.

A controller may also offer a *lane kernel* (:attr:`Controller.lane_kernel`), the same step
for a block of runs at once, so that the compiler vectorises it across runs::

    lane_kernel(t, y, ref, u_prev, params, state, log, u)

with one column per run: ``y`` (3, n), ``ref`` (4, n), ``params`` (P, n), ``state`` (S, n),
``log`` (L, n), ``u_prev`` and the output ``u`` (n,) (:data:`LANE_KERNEL_SIGNATURE`; no
``x_true``: the simulator uses the scalar kernel when :attr:`Controller.uses_true_state`).
Its loops should run over the runs innermost. Each run's result must not depend on the
other columns, and the scalar kernel should be the lane kernel on one column (as the
chapter-4 and chapter-6 families do with :func:`on_one_column`), so that both give the same
bits.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass, fields
from typing import ClassVar

import numba as nb
import numpy as np

from ehadata import compilation  # noqa: F401  (interleaves the loops compiled below; see ehadata.compilation)
from ehadata.errors import ConfigError
from ehadata.params import PlantParameters
from ehadata.result import SignalSpec

_VEC = nb.types.float64[::1]
#: The numba signature every controller kernel is compiled for.
KERNEL_SIGNATURE = nb.types.float64(nb.types.float64, _VEC, _VEC, _VEC, nb.types.float64, _VEC, _VEC, _VEC)
#: The kernel as a first-class function type (an argument of the compiled loops).
KERNEL_TYPE = nb.types.FunctionType(KERNEL_SIGNATURE)
_BLOCK = nb.types.float64[:, ::1]
#: The numba signature of a lane kernel (see the module docstring).
LANE_KERNEL_SIGNATURE = nb.types.void(nb.types.float64, _BLOCK, _BLOCK, _VEC, _BLOCK, _BLOCK, _BLOCK, _VEC)
#: The lane kernel as a first-class function type.
LANE_KERNEL_TYPE = nb.types.FunctionType(LANE_KERNEL_SIGNATURE)


def compiled(dispatcher, signature, *, only: bool = False) -> nb.core.registry.CPUDispatcher:
    """``dispatcher`` compiled for ``signature`` (loaded from numba's disk cache when it is there).

    Every compiled function of ehadata is compiled on first use, none at import, so that a run
    compiles only what its controller needs (:mod:`ehadata.simulation.compiled`). With
    ``only``, the dispatcher compiles nothing else afterwards: a function that takes kernels as
    :data:`KERNEL_TYPE` arguments then runs its one compiled loop for every controller (numba
    converts a kernel to the function type) instead of compiling a copy per kernel.
    """
    if signature.args not in dispatcher.overloads:
        dispatcher.compile(signature)
    if only:
        dispatcher.disable_compile()
    return dispatcher


def compiled_kernel(cls) -> nb.core.registry.CPUDispatcher:
    """The controller class's kernel, compiled for :data:`KERNEL_SIGNATURE` (cached on disk)."""
    kernel = cls.kernel
    if not isinstance(kernel, nb.core.registry.CPUDispatcher):
        raise TypeError(f"{cls.__name__}.kernel must be a numba.njit function; got {type(kernel).__name__}")
    return compiled(kernel, KERNEL_SIGNATURE)


def compiled_lane_kernel(cls) -> nb.core.registry.CPUDispatcher | None:
    """The controller class's lane kernel compiled for :data:`LANE_KERNEL_SIGNATURE`, or None."""
    kernel = cls.lane_kernel
    if kernel is None:
        return None
    if not isinstance(kernel, nb.core.registry.CPUDispatcher):
        raise TypeError(f"{cls.__name__}.lane_kernel must be a numba.njit function; got {type(kernel).__name__}")
    return compiled(kernel, LANE_KERNEL_SIGNATURE)


@nb.njit(cache=True)
def no_kernel(t, y, ref, x_true, u_prev, params, state, log):
    """Stands in for the scalar kernel when the simulator calls the lane kernel (it never calls
    this), so that the scalar kernel is compiled only for the runs that use it."""
    return 0.0


@nb.njit(cache=True)
def no_lane_kernel(t, y, ref, u_prev, params, state, log, u):
    """Stands in for the lane kernel of a controller that has none (the simulator then calls
    the scalar kernel run by run and never this)."""


@nb.njit(cache=True, inline="always", error_model="numpy")
def on_one_column(lane_kernel, t, y, ref, u_prev, params, state, log):
    """A lane kernel on one run's vectors: the scalar kernel of a controller that has a lane
    kernel (same arithmetic, so the same bits as that run in a block)."""
    u = np.empty(2)
    u[1] = u_prev
    lane_kernel(t, y.reshape((3, 1)), ref.reshape((4, 1)), u[1:], params.reshape((params.size, 1)),
                state.reshape((state.size, 1)), log.reshape((log.size, 1)), u[:1])
    return u[0]


@dataclass(frozen=True, kw_only=True)
class Controller(ABC):
    """Base class of every controller; subclasses are frozen dataclasses of gains.

    Class attributes
    ----------------
    name : str
        The scenario name (``"ch4-proposed"``).
    family : str
        The family whose compiled kernels the controller uses (``"ch4"``, ``"ch5"``,
        ``"ch6"``, ``"open-loop"``; empty for a user-written controller): the simulator
        compiles a family's kernels on its first run (:mod:`ehadata.simulation.compiled`).
    signals : tuple of SignalSpec
        What the kernel writes into ``log``, in order.
    state_names : tuple of str
        Layout of the state vector (for inspection and tests).
    default_sample_time_s : float
        Controller sample time T_s used when the scenario does not set one.
    default_plant_step_s : float
        RK4 plant step used when the scenario does not set one (at most T_s; docs/model.md §8).
    lane_kernel : numba dispatcher or None
        The optional block form of :meth:`kernel` (module docstring).
    """

    name: ClassVar[str] = ""
    family: ClassVar[str] = ""
    signals: ClassVar[tuple[SignalSpec, ...]] = ()
    state_names: ClassVar[tuple[str, ...]] = ()
    default_sample_time_s: ClassVar[float] = 2e-4
    default_plant_step_s: ClassVar[float] = 1e-4
    lane_kernel: ClassVar = None

    @staticmethod
    @abstractmethod
    def kernel(t, y, ref, x_true, u_prev, params, state, log):  # pragma: no cover - contract
        """The compiled step function (see the module docstring)."""

    @abstractmethod
    def parameters(self, nominal: PlantParameters, sample_time_s: float) -> np.ndarray:
        """Pack the gains and the nominal model into the kernel's parameter vector."""

    @abstractmethod
    def initial_state(self, y0: np.ndarray, ref0: np.ndarray, params: np.ndarray) -> np.ndarray:
        """The state vector at t = 0, from the first measurement and reference."""

    @property
    def uses_true_state(self) -> bool:
        """Whether the kernel reads ``x_true`` (debugging modes); the simulator then fills it."""
        return False

    def step(self, t, y, ref, x_true, u_prev, params, state):
        """Batched, pure step: arrays with a leading run axis; returns ``(u, log, new_state)``."""
        y, ref, x_true, params = (np.ascontiguousarray(np.atleast_2d(np.asarray(a, dtype=np.float64)))
                                  for a in (y, ref, x_true, params))
        new_state = np.array(np.atleast_2d(state), dtype=np.float64, copy=True)
        n = new_state.shape[0]
        log = np.zeros((n, len(self.signals)))
        u_prev = np.array(np.broadcast_to(np.asarray(u_prev, dtype=np.float64), (n,)))
        u = compiled(_step_batch, _STEP_BATCH_SIGNATURE, only=True)(compiled_kernel(type(self)), float(t), y, ref, x_true,
                                                         u_prev, params, new_state, log)
        return u, log, new_state

    @classmethod
    def from_options(cls, options: dict | None, *, field: str = "gains") -> "Controller":
        """Build with gains overridden by a ``[gains]`` table, refusing unknown names."""
        options = dict(options or {})
        known = {f.name for f in fields(cls)}
        for key in options:
            if key not in known:
                raise ConfigError(f"{field}.{key} is not a gain of {cls.name}; allowed: "
                                  f"{', '.join(sorted(known)) or '(none)'}")
        return cls(**options)


_MAT = nb.types.float64[:, ::1]
_STEP_BATCH_SIGNATURE = nb.types.float64[::1](KERNEL_TYPE, nb.types.float64, _MAT, _MAT, _MAT, _VEC, _MAT, _MAT, _MAT)


@nb.njit(cache=True)
def _step_batch(kernel, t, y, ref, x_true, u_prev, params, state, log):
    n = state.shape[0]
    u = np.empty(n)
    for r in range(n):
        u[r] = kernel(t, y[r], ref[r], x_true[r], u_prev[r], params[r], state[r], log[r])
    return u
