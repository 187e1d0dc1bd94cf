""":func:`simulate`: a batch of scenarios through the compiled closed loop, as a typed result.

The driver checks that the scenarios can share one loop, orders the runs so that runs that
cost alike share blocks (:func:`schedule`), packs their parameters, faults, events, sensors,
references and controller vectors into a :class:`~ehadata.simulation.batch.Batch`, runs
:func:`~ehadata.simulation.batch.simulate_batch` and wraps the records in a
:class:`~ehadata.result.SimulationResult`, in the caller's run order.
"""

from __future__ import annotations

import math
from collections.abc import Collection, Sequence

import numpy as np

from ehadata.errors import ConfigError
from ehadata.faults import fault_table
from ehadata.references import reference_derivatives
from ehadata.result import STATUS_DIVERGED, SignalSpec, SimulationResult
from ehadata.simulation.batch import Batch, LoopSettings, Records, RunInputs, simulate_batch
from ehadata.simulation.compiled import loop_kernels
from ehadata.simulation.noise import noise_seed
from ehadata.simulation.records import RecordPool, record_array
from ehadata.simulation.specs import BASE_SPECS, TRUTH_SPECS
from ehadata.simulation.steps import REASONS, Limits, events


def schedule(scenarios) -> np.ndarray:
    """The order in which the runs are simulated: runs that cost alike share blocks.

    A block takes the finer leakage plant step in a sample when any of its runs needs it, and
    evaluates the fault values and the orifice flow when any run has them, so runs are
    ordered by their first leakage (fault or disturbance, never = last), then by whether they
    have actuator faults, sensor faults and sensor noise, then by batch position. Each run's
    arithmetic is independent of its block, so the order changes the speed, never the data.
    """
    def cost(i):
        sc = scenarios[i]
        leaks = [f.onset_s for f in sc.faults if f.kind == "leakage"]
        if sc.disturbance.leak_coefficient:
            leaks.append(sc.disturbance.leak_start_s)
        return (min(leaks, default=math.inf), any(not f.kind.startswith("sensor_") for f in sc.faults),
                any(f.kind.startswith("sensor_") for f in sc.faults), not sc.sensors.is_ideal, i)

    return np.array(sorted(range(len(scenarios)), key=cost), dtype=np.int64)


def _check_batch(scenarios, seeds) -> None:
    """One loop serves the batch: shared timing, saturation and controller class; one seed a run."""
    first = scenarios[0]
    ctrl_type = type(first.controller)
    for i, sc in enumerate(scenarios):
        for attr in ("duration_s", "sample_time_s", "plant_step_s", "leakage_plant_step_s", "u_max_v"):
            if getattr(sc, attr) != getattr(first, attr):
                raise ConfigError(f"scenarios[{i}].{attr} must equal scenarios[0].{attr} = "
                                  f"{getattr(first, attr)} within one batch; got {getattr(sc, attr)}")
        if type(sc.controller) is not ctrl_type:
            raise ConfigError(f"scenarios[{i}].controller must be {first.controller.name} like scenarios[0] "
                              f"within one batch; got {sc.controller.name}")
    if len(seeds) != len(scenarios):
        raise ConfigError(f"seeds must have one entry per scenario ({len(scenarios)}); got {len(seeds)}")


def _record_every(record_interval_s, ts) -> int:
    if record_interval_s is None:
        return 1
    ratio = record_interval_s / ts
    every = int(round(ratio))
    if every < 1 or abs(ratio - every) > 1e-9 * max(1.0, ratio):
        raise ConfigError(f"record_interval_s must be a positive multiple of sample_time_s = {ts}; "
                          f"got {record_interval_s}")
    return every


def _run_inputs(batch, seeds, order) -> RunInputs:
    """The per-run inputs of the scenarios ``batch`` (in simulation order)."""
    n = len(batch)
    ts = batch[0].sample_time_s
    n_ft = max(1, max(len(sc.faults) for sc in batch))
    evs = [events(sc) for sc in batch]
    ev = np.full((n, max(1, max(len(e) for e in evs))), np.inf)
    for i, e in enumerate(evs):
        ev[i, :len(e)] = e
    cps = [sc.controller.parameters(sc.plant, ts) for sc in batch]
    cp = np.zeros((n, max(1, max(p.size for p in cps))))
    for i, p in enumerate(cps):
        cp[i, :p.size] = p
    ref0 = np.empty(4)
    cs_list = []
    for sc, p in zip(batch, cps):
        reference_derivatives(0.0, sc.reference.vector(), ref0)
        cs_list.append(sc.controller.initial_state(sc.initial_measurement(), ref0.copy(), p))
    c = np.ascontiguousarray
    return RunInputs(
        plant=c(np.stack([sc.true_plant.vector() for sc in batch])),
        disturbance=c(np.stack([sc.disturbance.vector() for sc in batch])),
        faults=c(np.stack([fault_table(sc.faults, n_ft) for sc in batch])),
        n_faults=np.array([len(sc.faults) for sc in batch], dtype=np.int64),
        events=ev,
        sensors=c(np.stack([sc.sensors.vector() for sc in batch])),
        reference=c(np.stack([sc.reference.vector() for sc in batch])),
        controller_params=cp,
        controller_state=c(np.stack(cs_list) if cs_list[0].size else np.zeros((n, 0))),
        initial_state=c(np.stack([sc.initial_state() for sc in batch])),
        noise_state=np.array([noise_seed(seeds[i]) for i in order], dtype=np.uint64),
        row=order,
    )


def _records(n, n_rec, n_log, every_run_faulty, pool) -> Records:
    def new(kind, shape, dtype=np.float64, populate=True, zeroed=False):
        if pool is None:
            return record_array(shape, dtype, populate)
        return pool.array(kind, shape, dtype, populate, zeroed)

    # every record of every run is written but the ground truth of fault-free runs and after a divergence
    return Records(
        state=new("state", (n, n_rec, 3)), measured=new("measured", (n, n_rec, 3)),
        command=new("command", (n, n_rec)), reference=new("reference", (n, n_rec)),
        truth_magnitude=new("truth_magnitude", (n, n_rec, 6), populate=every_run_faulty, zeroed=True),
        truth_active=new("truth_active", (n, n_rec, 6), np.int8, populate=every_run_faulty, zeroed=True),
        log=new("log", (n, n_rec, n_log)),
        status=np.zeros(n, dtype=np.int8), reason=np.zeros(n, dtype=np.int8), diverged_at_s=np.zeros(n))


def _signals(rec: Records, ctrl) -> dict[str, np.ndarray]:
    signals = {
        "position_m": rec.state[:, :, 0], "velocity_m_s": rec.state[:, :, 1],
        "load_pressure_pa": rec.state[:, :, 2], "valve_voltage_v": rec.command,
        "measured_position_m": rec.measured[:, :, 0], "measured_velocity_m_s": rec.measured[:, :, 1],
        "measured_load_pressure_pa": rec.measured[:, :, 2], "reference_position_m": rec.reference,
    }
    for c, spec in enumerate(TRUTH_SPECS[:6]):
        signals[spec.name] = rec.truth_magnitude[:, :, c]
    signals["fault_active"] = rec.truth_active
    for c, spec in enumerate(ctrl.signals):
        signals[spec.name] = rec.log[:, :, c]
    return signals


def simulate(scenarios, *, seeds: Sequence[int] | None = None, record_interval_s: float | None = None,
             groups: Collection[str] | None = None, limits: Limits = Limits(),
             pool: RecordPool | None = None) -> SimulationResult:
    """Simulate a batch of scenarios through the compiled closed loop.

    Parameters
    ----------
    scenarios : Scenario or sequence of Scenario
        All must share controller type, ``duration_s``, ``sample_time_s`` and
        ``plant_step_s``; everything else (faults, parameters, disturbances, gains, seeds)
        may differ per run.
    seeds : sequence of int, optional
        Per-run noise seeds; default each scenario's own ``seed``.
    record_interval_s : float, optional
        Recording interval, a multiple of the sample time (default: every sample).
    groups : collection of str, optional
        Signal groups to return (default all); see :mod:`ehadata.result`.
    limits : Limits
        Divergence limits.
    pool : RecordPool, optional
        Where the record arrays come from (default: fresh arrays). With a pool, the result's
        signals are the pool's buffers, overwritten by the pool's next call; the values are the
        same either way.

    Returns
    -------
    SimulationResult
    """
    from ehadata.scenario import Scenario

    if isinstance(scenarios, Scenario):
        scenarios = [scenarios]
    scenarios = tuple(scenarios)
    if not scenarios:
        raise ConfigError("scenarios must be a non-empty sequence of Scenario; got an empty one")
    if seeds is None:
        seeds = [sc.seed for sc in scenarios]
    _check_batch(scenarios, seeds)
    first = scenarios[0]
    n = len(scenarios)
    order = schedule(scenarios)
    runs = [scenarios[i] for i in order]  # the runs in simulation order; records go back to row order[i]
    ts = first.sample_time_s
    rec_every = _record_every(record_interval_s, ts)
    n_rec = -(-first.n_samples // rec_every)
    inputs = _run_inputs(runs, seeds, order)
    ctrl = first.controller
    records = _records(n, n_rec, len(ctrl.signals), bool(np.all(inputs.n_faults > 0)), pool)
    need_truth = any(sc.controller.uses_true_state for sc in scenarios)
    use_lanes = type(ctrl).lane_kernel is not None and not need_truth
    settings = LoopSettings(
        n_samples=int(first.n_samples), sample_time_s=float(ts), n_substeps=int(first.n_substeps),
        n_leak_substeps=int(first.n_leak_substeps), record_every=int(rec_every), u_max_v=float(first.u_max_v),
        pressure_limit_factor=float(limits.pressure_factor), position_limit_m=float(limits.position_m),
        use_lanes=bool(use_lanes), need_truth=bool(need_truth))
    kernel, lane_kernel = loop_kernels(type(ctrl), use_lanes=use_lanes)
    simulate_batch(kernel, lane_kernel, Batch(inputs=inputs, settings=settings, records=records))
    status, div_t, div_reason = (np.empty_like(a) for a in (records.status, records.diverged_at_s, records.reason))
    status[order], div_t[order], div_reason[order] = records.status, records.diverged_at_s, records.reason

    signals = _signals(records, ctrl)
    specs: dict[str, SignalSpec] = {s.name: s for s in BASE_SPECS + TRUTH_SPECS + tuple(ctrl.signals)}
    if groups is not None:
        groups = set(groups)
        specs = {k: s for k, s in specs.items() if s.group in groups}
        signals = {k: v for k, v in signals.items() if k in specs}
    time_s = (np.arange(n_rec) * rec_every) * ts  # the same products k * T_s as the loop
    return SimulationResult(
        time_s=time_s,
        signals=signals,
        specs=specs,
        status=status,
        diverged_at_s=np.where(status == STATUS_DIVERGED, div_t, np.nan),
        divergence_reason=tuple(REASONS[int(c)] for c in div_reason),
        scenarios=scenarios,
        seeds=np.array([int(s) if not isinstance(s, np.random.SeedSequence) else noise_seed(s)
                        for s in seeds], dtype=np.uint64),
    )
