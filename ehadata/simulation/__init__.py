"""Closed-loop simulation engine: a batch of runs through one compiled loop.

For every run and every controller sample ``t_k = k T_s``:

1. the sensors return ``y_k = Q(x(t_k) + f_s(t_k) + n_k)`` (:mod:`ehadata.sensors`);
2. the controller kernel computes ``u_k`` from ``y_k`` and the reference (its state is
   passed in and returned); the command is saturated at ``+-u_max``;
3. the plant (3.6) is integrated over ``[t_k, t_k + T_s)`` with ``u_k`` held (zero-order hold)
   by fixed-step RK4 at the plant step ``h``, stepping exactly to every fault onset or end
   and disturbance switch inside the interval; the sensor-fault states ``f' = d_s f + theta``
   (6.2) are integrated alongside.

A run is stopped as *diverged* when its state is not finite, ``|P_L|`` exceeds the
pressure limit or ``|y|`` the position limit; its remaining samples are NaN and the other
runs of the batch are unaffected. Each run's noise comes only from its own seed, so a batch
equals the same runs simulated one by one, bit for bit.

How it is fast: the runs advance in lock-step in blocks of :data:`BLOCK`, every per-run
quantity stored as a row with one column per run, and each step of the sample (measurement,
noise, step planning, fault values, RK4, divergence) is a loop over the block's runs that
LLVM vectorises (AVX2/AVX-512; ``exp``, ``tanh``, ``log``, ``cos`` and the SOED's ``|x|^(2/3)``
come from :mod:`ehadata.vecmath`, since this numba has no vector math library). Controllers
with a lane kernel (the chapter-4 and chapter-6 families) are called once per block and
sample; the others run by run. A sample in which an event (fault onset or end, disturbance
switch) falls is integrated for that run alone, split at the event. None of this changes a
run's arithmetic (``tests/test_lanes.py`` keeps lane kernel = scalar kernel and block =
single run).

Where things are:

* :mod:`~ehadata.simulation.driver` -- :func:`simulate`: checks, run order, packing, the result;
* :mod:`~ehadata.simulation.batch` -- the typed batch (:class:`~ehadata.simulation.batch.Batch`)
  and the compiled lock-step loop over samples;
* :mod:`~ehadata.simulation.compiled` -- what is compiled when, per controller family;
* :mod:`~ehadata.simulation.lanes` -- a block's plant state (rows ``L_*``) and its RK4 step;
* :mod:`~ehadata.simulation.steps` -- plant steps per sample, events, the split sample,
  divergence and its :class:`Limits`;
* :mod:`~ehadata.simulation.sensor_faults` -- the sensor-fault dynamics (6.2);
* :mod:`~ehadata.simulation.noise` -- seeded noise streams and quantisation;
* :mod:`~ehadata.simulation.records` -- record buffers, ground truth, the output arrays;
* :mod:`~ehadata.simulation.specs` -- names, units and groups of the recorded signals.
"""

from ehadata.faults import SENSOR_CHANNELS
from ehadata.result import STATUS_OK
from ehadata.simulation.driver import simulate
from ehadata.simulation.lanes import BLOCK
from ehadata.simulation.noise import noise_seed
from ehadata.simulation.specs import BASE_SPECS, TRUTH_SPECS
from ehadata.simulation.steps import REASONS, Limits

__all__ = ["simulate", "Limits", "BASE_SPECS", "TRUTH_SPECS", "REASONS", "BLOCK", "STATUS_OK", "SENSOR_CHANNELS",
           "noise_seed"]
