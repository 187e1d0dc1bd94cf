"""EKF and UKF on the plant model (3.6) with normalised-innovation chi-square tests.

Model (docs/model.md §1.1, nominal parameters of the run), augmented with two random-walk
disturbance states so that the slowly varying load, friction and flow errors do not
show up as faults::

    y'   = v
    v'   = -(B/m) v + w_a P_L + a_d                       (3.6), a_d lumps phi_1
    P_L' = -p_b v - p_c P_L + p_a u sqrt(P_s - sgn(u) P_L) + q_d    q_d lumps phi_2
    a_d' = w_a(t),  q_d' = w_q(t)                         (random walks)

The filter works in scaled coordinates (mm, mm/s, bar, mm/s^2, bar/s) for conditioning,
at the interval ``interval_s`` (a multiple of the file's), with the stored command averaged
over each interval (the zero-order-held input) and RK4 sub-steps of at most ``1e-4`` s
(the hydraulic mode is at 1750 rad/s, docs/model.md §8). The EKF's transition Jacobian is the exact
derivative of the RK4 map for the model linearised at the prior.

Test statistic: the normalised innovation squared ``NIS_k = nu_k^T S_k^-1 nu_k``, with
``nu_k = z_k - h(x_k^-)`` and ``S_k`` the filter's innovation covariance; for a consistent
filter it is chi-square with ``m`` degrees of freedom (``m`` = number of measured
channels), so its mean is ``m`` [1]_. The score is the mean NIS over the last
``window_s`` (chi-square with ``m N`` degrees of freedom over ``N`` steps, divided by
``N``), higher = more faulty; channel scores are the per-channel ``nu_i^2 / S_ii``.

``fit`` learns the noise levels from healthy training runs: the measurement covariance
``R`` by covariance matching, ``R = E[nu nu^T] - H P^- H^T`` (diagonal, floored),
iterated ``n_matching`` times [2]_, and then one scale ``nis_scale_ = mean NIS / m`` so
that the training mean is ``m``. Held-out healthy runs must then show a mean near ``m``
(tested in ``tests/diagnosers``).

Speed. filterpy does the filtering (``predict``/``update``); around it, the commands held
over each interval and the valid span of every run are computed with arrays before the loop,
the transition and its Jacobian are compiled (numba), and the UKF's sigma points
(:class:`_MerwePoints`), their propagation and the cross covariance are computed without
per-point Python loops (the same points and sums as filterpy's). Measured on the quickstart
file at 1 kHz: about 30 us (EKF) and 65 us (UKF) per filter step, against 74 and 232 us
before. ``interval_s`` above the file's interval runs the filter on a decimated grid (fewer
steps; the RK4 sub-steps keep the model accurate): on quickstart ``interval_s=2e-3`` makes
``ehadata evaluate --diagnoser ekf`` about 2.4 times faster but misses more faults (held-out
missed-detection rate 0.14 against 0.08, run AUC 0.86 against 0.92), so the default stays at
1 ms.

References
----------
.. [1] Y. Bar-Shalom, X. R. Li and T. Kirubarajan, *Estimation with Applications to
   Tracking and Navigation*, Wiley, 2001, section 5.4 (NIS consistency test).
.. [2] R. K. Mehra, "On the identification of variances and adaptive Kalman filtering",
   *IEEE Trans. Automatic Control* 15(2), 175-184, 1970.
.. [3] R. R. Labbe, *FilterPy*, https://filterpy.readthedocs.io (ExtendedKalmanFilter,
   UnscentedKalmanFilter, MerweScaledSigmaPoints).
.. [4] E. A. Wan and R. van der Merwe, "The unscented Kalman filter for nonlinear
   estimation", *Proc. IEEE AS-SPCC*, 153-158, 2000.
"""

from __future__ import annotations

import math
import warnings

import numba as nb
import numpy as np
from filterpy.kalman import ExtendedKalmanFilter, MerweScaledSigmaPoints, UnscentedKalmanFilter
from scipy.linalg import LinAlgWarning

from ehadata import compilation  # noqa: F401  (interleaves the loops compiled below; see ehadata.compilation)
from ehadata.diagnosers.base import Diagnoser, hold
from ehadata.diagnosers.runs import Runs
from ehadata.errors import NotApplicableError, bad_value
from ehadata.params import PlantParameters

MEASUREMENTS = {"position": ("measured_position_m", 0, 1e3),
                "velocity": ("measured_velocity_m_s", 1, 1e3),
                "pressure": ("measured_load_pressure_pa", 2, 1e-5)}
#: Scale of each state: SI value times scale = filter coordinate.
STATE_SCALE = np.array([1e3, 1e3, 1e-5, 1e3, 1e-5])
N_X = 5
MAX_SUBSTEP_S = 1e-4


def _model_constants(plant: PlantParameters) -> np.ndarray:
    """``[B/m, w_a', p_b', p_c, p_a', P_s']`` in the scaled coordinates."""
    return np.array([plant.b_over_m, plant.w_a * 1e8, plant.p_b * 1e-8, plant.p_c,
                     plant.p_a * 1e-5, plant.supply_pressure_pa * 1e-5])


@nb.njit(cache=True, inline="always")
def _rhs(x, u, c, out):
    bm, wa, pb, pc, pa, ps = c[0], c[1], c[2], c[3], c[4], c[5]
    p = x[2]
    arg = ps - p if u >= 0.0 else ps + p
    flow = pa * u * math.sqrt(arg * 1e5) if arg > 0.0 else 0.0
    out[0] = x[1]
    out[1] = -bm * x[1] + wa * p + x[3]
    out[2] = -pb * x[1] - pc * p + flow + x[4]
    out[3] = 0.0
    out[4] = 0.0


@nb.njit(cache=True)
def transition(x, u, c, dt, nsub):
    """RK4 map of the augmented model over ``dt`` in ``nsub`` sub-steps (scaled coordinates)."""
    h = dt / nsub
    z = x.copy()
    k1 = np.empty(5)
    k2 = np.empty(5)
    k3 = np.empty(5)
    k4 = np.empty(5)
    tmp = np.empty(5)
    for _ in range(nsub):
        _rhs(z, u, c, k1)
        for i in range(5):
            tmp[i] = z[i] + 0.5 * h * k1[i]
        _rhs(tmp, u, c, k2)
        for i in range(5):
            tmp[i] = z[i] + 0.5 * h * k2[i]
        _rhs(tmp, u, c, k3)
        for i in range(5):
            tmp[i] = z[i] + h * k3[i]
        _rhs(tmp, u, c, k4)
        for i in range(5):
            z[i] += h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])
    return z


@nb.njit(cache=True)
def transition_jacobian(x, u, c, dt, nsub):
    """``(T4(h A))^nsub`` with ``A`` the model Jacobian at ``x`` and ``T4`` the RK4 polynomial."""
    bm, wa, pb, pc, pa, ps = c[0], c[1], c[2], c[3], c[4], c[5]
    p = x[2]
    arg = ps - p if u >= 0.0 else ps + p
    dflow = 0.0
    if arg > 0.0:
        # d/dp [pa u sqrt(1e5 (ps -+ p))] = -+ pa u 1e5 / (2 sqrt(1e5 arg))
        dflow = -math.copysign(1.0, u) * pa * u * 1e5 / (2.0 * math.sqrt(arg * 1e5)) if u != 0.0 else 0.0
    A = np.zeros((5, 5))
    A[0, 1] = 1.0
    A[1, 1] = -bm
    A[1, 2] = wa
    A[1, 3] = 1.0
    A[2, 1] = -pb
    A[2, 2] = -pc + dflow
    A[2, 4] = 1.0
    h = dt / nsub
    hA = h * A
    hA2 = hA @ hA
    hA3 = hA2 @ hA
    T = np.eye(5) + hA + hA2 / 2.0 + hA3 / 6.0 + hA3 @ hA / 24.0
    F = np.eye(5)
    for _ in range(nsub):
        F = T @ F
    return F


@nb.njit(cache=True)
def transition_many(xs, u, c, dt, nsub):
    """:func:`transition` of every row of ``xs`` (the UKF's sigma points), shape ``(n_points, 5)``."""
    out = np.empty_like(xs)
    for i in range(xs.shape[0]):
        out[i] = transition(xs[i], u, c, dt, nsub)
    return out


class _MerwePoints(MerweScaledSigmaPoints):
    """filterpy's scaled sigma points [4]_, computed without the per-point Python loop.

    ``X_0 = x``, ``X_{1..n} = x + U_k``, ``X_{n+1..2n} = x - U_k`` with ``U`` the rows of the
    upper Cholesky factor of ``(lambda + n) P``, ``lambda = alpha^2 (n + kappa) - n`` (the
    same points and order as ``MerweScaledSigmaPoints.sigma_points``).
    """

    def sigma_points(self, x, P):
        n = self.n
        lam = self.alpha ** 2 * (n + self.kappa) - n
        U = np.linalg.cholesky((lam + n) * P).T
        return np.concatenate([x[None, :], x + U, x - U], axis=0)


class _PlantUKF(UnscentedKalmanFilter):
    """filterpy's UKF with the sigma points propagated in one compiled call, and the
    cross covariance ``P_xz = sum_i W_c,i (X_i - x)(Z_i - z)^T`` as one product."""

    def setup(self, c, nsub):
        self._c, self._nsub = c, nsub

    def compute_process_sigmas(self, dt, fx=None, **fx_args):
        sigmas = self.points_fn.sigma_points(self.x, self.P)
        self.sigmas_f = transition_many(sigmas, float(fx_args.get("u", 0.0)), self._c, dt, self._nsub)

    def cross_variance(self, x, z, sigmas_f, sigmas_h):
        return ((sigmas_f - x) * self.Wc[:, None]).T @ (sigmas_h - z)


class _PlantEKF(ExtendedKalmanFilter):
    """filterpy's EKF with the nonlinear state prediction (its documented extension point)."""

    def setup(self, c, dt, nsub, H):
        self._c, self._dt, self._nsub = c, dt, nsub
        idx = np.argmax(H, axis=1)
        self.h_jacobian = lambda x: H          # linear measurement of states idx
        self.h_x = lambda x: x[idx]

    def predict_x(self, u=0):
        self.F = transition_jacobian(self.x, float(u), self._c, self._dt, self._nsub)
        self.x = transition(self.x, float(u), self._c, self._dt, self._nsub)


def end_at_invalid_covariance(nu: np.ndarray, S: np.ndarray, hph: np.ndarray) -> np.ndarray:
    """End each run at its first step whose innovation covariance is non-finite or not
    numerically positive definite.

    Such a step has no meaningful NIS (``nu^T S^-1 nu`` is undefined or all rounding error):
    like a failed filter update it ends the run, so ``nu``, ``S`` and ``hph`` are set to NaN,
    in place, from that step on, and the run's score is NaN from there (the invalid tail of the
    evaluation). Not positive definite means a diagonal entry ``<= 0``, or, for ``S`` scaled to a
    unit diagonal (``D^-1/2 S D^-1/2``, so that the test does not depend on the channels'
    units), a smallest eigenvalue of at most ``m * eps`` times the largest (eps of float64): a
    condition number beyond what double precision resolves. Exactly singular and indefinite
    ``S`` are included.

    Parameters
    ----------
    nu : ndarray, shape (n_runs, n_steps, m)
        Innovations; NaN where the filter did not run.
    S, hph : ndarray, shape (n_runs, n_steps, m, m)
        Innovation covariances and ``H P^- H^T``.

    Returns
    -------
    ndarray of int, shape (n_runs,)
        The first invalid step of each run (``n_steps`` when there is none).
    """
    n_runs, n_steps, m = nu.shape
    ran = np.all(np.isfinite(nu), axis=2)
    finite = np.all(np.isfinite(S), axis=(2, 3))
    Sf = np.where((ran & finite)[..., None, None], S, np.eye(m))
    d = np.diagonal(Sf, axis1=2, axis2=3)
    positive = np.all(d > 0.0, axis=2)
    scale = 1.0 / np.sqrt(np.where(positive[..., None], d, 1.0))
    C = 0.5 * (Sf + np.swapaxes(Sf, 2, 3)) * scale[..., :, None] * scale[..., None, :]
    lam = np.linalg.eigvalsh(C)   # ascending
    definite = positive & (lam[..., 0] > m * np.finfo(float).eps * np.abs(lam[..., -1]))
    invalid = ran & (~finite | ~definite)
    first = np.where(invalid.any(axis=1), np.argmax(invalid, axis=1), n_steps)
    tail = np.arange(n_steps)[None, :] >= first[:, None]
    nu[tail] = np.nan
    S[tail] = np.nan
    hph[tail] = np.nan
    return first


class _KalmanBase(Diagnoser):
    """Common parameters and the filtering loop of :class:`Ekf` and :class:`Ukf`.

    Parameters
    ----------
    measurements : tuple of str, default ("position", "velocity", "pressure")
        Measured channels used (``m`` = their number).
    interval_s : float, default 1e-3
        Filter interval [s] (rounded to a multiple of the file's interval, at least it).
    window_s : float, default 0.02
        Averaging window of the NIS score [s].
    disturbance_noise : tuple of float, default (2e3, 50.0)
        Random-walk intensities of ``a_d`` [mm/s^2/sqrt(s)] and ``q_d`` [bar/s/sqrt(s)].
    state_noise : tuple of float, default (1e-3, 1.0, 0.05)
        Process-noise intensities of ``y, v, P_L`` [mm, mm/s, bar per sqrt(s)].
    measurement_noise : tuple of float, default (0.005, 1.0, 0.02)
        Initial standard deviations of ``y, v, P_L`` [mm, mm/s, bar], refined by ``fit``.
    n_matching : int, default 3
        Covariance-matching iterations of ``fit``.
    max_fit_runs : int, default 8
        Healthy training runs used to learn the noise levels.
    plant : PlantParameters, optional
        Nominal model; default each run's nominal plant.
    **common
        See :class:`~ehadata.diagnosers.base.Diagnoser`.

    Attributes
    ----------
    R_ : ndarray, shape (m, m)
        Learned measurement covariance (scaled coordinates).
    nis_scale_ : float
        Mean training NIS divided by ``m``; the score is divided by it.
    """

    def __init__(self, *, measurements=("position", "velocity", "pressure"), interval_s: float = 1e-3,
                 window_s: float = 0.02, disturbance_noise=(2e3, 50.0), state_noise=(1e-3, 1.0, 0.05),
                 measurement_noise=(0.005, 1.0, 0.02), n_matching: int = 3, max_fit_runs: int = 8,
                 plant: PlantParameters | None = None, **common) -> None:
        super().__init__(**common)
        self.measurements = measurements
        self.interval_s = interval_s
        self.window_s = window_s
        self.disturbance_noise = disturbance_noise
        self.state_noise = state_noise
        self.measurement_noise = measurement_noise
        self.n_matching = n_matching
        self.max_fit_runs = max_fit_runs
        self.plant = plant

    # -------------------------------------------------------------- configuration
    def _meas(self):
        ms = tuple(self.measurements)
        if not ms or any(m not in MEASUREMENTS for m in ms) or len(set(ms)) != len(ms):
            raise bad_value(f"{self.name}.measurements", f"distinct names among {', '.join(MEASUREMENTS)}",
                            self.measurements)
        return ms

    @property
    def requires(self) -> tuple[str, ...]:
        return tuple(MEASUREMENTS[m][0] for m in self._meas()) + ("valve_voltage_v",)

    @property
    def channels(self) -> tuple[str, ...]:
        return ("nis",) + self._meas()

    def _stride(self, runs: Runs) -> int:
        if not (isinstance(self.interval_s, (int, float)) and self.interval_s > 0):
            raise bad_value(f"{self.name}.interval_s", "a float > 0 [s]", self.interval_s)
        return max(1, int(round(self.interval_s / runs.dt_s)))

    def _q(self, dt: float) -> np.ndarray:
        s = np.r_[np.asarray(self.state_noise, float), np.asarray(self.disturbance_noise, float)]
        if s.shape != (5,) or not np.all(np.isfinite(s)) or np.any(s < 0):
            raise bad_value(f"{self.name}.state_noise/disturbance_noise", "3 and 2 finite floats >= 0",
                            (self.state_noise, self.disturbance_noise))
        return np.diag(s ** 2 * dt)

    def _r0(self) -> np.ndarray:
        sd = np.asarray(self.measurement_noise, float)
        if sd.shape != (3,) or not np.all(sd > 0):
            raise bad_value(f"{self.name}.measurement_noise", "3 floats > 0", self.measurement_noise)
        idx = [MEASUREMENTS[m][1] for m in self._meas()]
        return np.diag(sd[idx] ** 2)

    # -------------------------------------------------------------- filtering
    def _make_filter(self, c, dt, nsub, H):
        """A new filterpy filter for model constants ``c`` (state, covariances set by the caller)."""
        raise NotImplementedError

    def _filter(self, runs: Runs, R: np.ndarray):
        """Innovations of every run: ``nu (n, K, m)``, ``S (n, K, m, m)``, ``HPH (n, K, m, m)``, step indices.

        Everything that does not need the filter's state is computed up front with arrays
        (the held command of every interval, the last valid step of every run); the loop
        then only calls filterpy's ``predict`` and ``update``.
        """
        ms = self._meas()
        stride = self._stride(runs)
        dt = stride * runs.dt_s
        nsub = max(1, int(math.ceil(dt / MAX_SUBSTEP_S - 1e-9)))
        n_t = runs.time_s.shape[0]
        at = np.arange(0, n_t - stride + 1, stride)
        m = len(ms)
        zs = np.stack([runs.signal(MEASUREMENTS[k][0])[:, at] * MEASUREMENTS[k][2] for k in ms], axis=2)
        u_all = runs.signal("valve_voltage_v")
        # the command held over interval j: the mean of the stored samples [at_j, at_j + stride)
        u_held = u_all[:, : at.size * stride].reshape(len(runs), at.size, stride).mean(axis=2)
        n_runs = len(runs)
        nu = np.full((n_runs, at.size, m), np.nan)
        S = np.full((n_runs, at.size, m, m), np.nan)
        hph = np.full((n_runs, at.size, m, m), np.nan)
        H = np.zeros((m, N_X))
        idx = np.array([MEASUREMENTS[k][1] for k in ms])
        H[np.arange(m), idx] = 1.0
        Q = self._q(dt)
        # step j is valid while its command and its measurement (at the end of the interval) are finite
        z_end = np.stack([runs.signal(MEASUREMENTS[k][0])[:, at + stride - 1] for k in ms], axis=2)
        good = np.isfinite(u_held) & np.all(np.isfinite(z_end), axis=2)
        n_good = np.where(good.all(axis=1), at.size, np.argmin(good, axis=1))
        P0 = np.diag([1e-2, 1.0, 1e-2, 1e4, 1e2])
        sel = np.ix_(idx, idx)
        # steps whose S is too ill-conditioned to invert (scipy warns on each) are ended below
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", LinAlgWarning)
            for r in range(n_runs):
                if n_good[r] == 0:
                    continue
                sc = runs.scenario(r)
                plant = self.plant if self.plant is not None else sc.plant
                c = _model_constants(plant)
                y0 = np.zeros(N_X)
                y0[:3] = sc.initial_state() * STATE_SCALE[:3]
                f = self._make_filter(c, dt, nsub, H)
                f.x, f.P, f.Q, f.R = y0, P0.copy(), Q, R
                # the initial state is given: no innovation at the first step
                nu[r, 0] = 0.0
                S[r, 0] = R
                hph[r, 0] = 0.0
                u_r, z_r = u_held[r], zs[r]
                for j in range(1, int(n_good[r])):
                    # predict over the previous interval with its held command
                    if not (self._predict(f, float(u_r[j - 1])) and self._update(f, z_r[j], H)):
                        break
                    nu[r, j] = f.y
                    S[r, j] = f.S
                    hph[r, j] = f.P_prior[sel]
        end_at_invalid_covariance(nu, S, hph)
        return nu, S, hph, at

    @staticmethod
    def _predict(f, u) -> bool:
        """Predict over one interval; False when the filter has lost the run (a singular covariance)."""
        try:
            f.predict(u=u)
        except np.linalg.LinAlgError:  # the UKF's Cholesky factor of a covariance that is not positive definite
            return False
        return True

    def _update(self, f, z, H) -> bool:
        raise NotImplementedError

    # -------------------------------------------------------------- contract
    def _fit(self, runs: Runs) -> None:
        healthy = runs.subset(np.flatnonzero(runs.healthy)[: int(self.max_fit_runs)])
        if len(healthy) == 0:
            raise NotApplicableError(f"diagnoser {self.name!r}: fit needs healthy training runs")
        m = len(self._meas())
        R = self._r0()
        floor = np.diag(R) * 1e-4
        skip = healthy.time_s >= healthy.time_s[0] + self.arm_s
        for _ in range(max(0, int(self.n_matching))):
            nu, S, hph, at = self._filter(healthy, R)
            use = skip[at]
            v = nu[:, use].reshape(-1, m)
            ok = np.all(np.isfinite(v), axis=1)
            C = v[ok].T @ v[ok] / max(1, ok.sum())
            Hp = np.nanmean(hph[:, use].reshape(-1, m, m)[ok], axis=0)
            R = np.diag(np.maximum(np.diag(C - Hp), floor))
        self.R_ = R
        nu, S, _, at = self._filter(healthy, R)
        nis = self._nis(nu, S)[:, skip[at]]
        self.nis_scale_ = float(np.nanmean(nis) / m)

    @staticmethod
    def _nis(nu, S):
        bad = ~np.all(np.isfinite(nu), axis=2)
        Sf = np.where(bad[..., None, None], np.eye(nu.shape[2]), S)
        nuf = np.where(bad[..., None], 0.0, nu)
        sol = np.linalg.solve(Sf, nuf[..., None])[..., 0]
        out = np.einsum("...i,...i->...", nuf, sol)
        out[bad] = np.nan
        return out

    def nis(self, runs: Runs) -> tuple[np.ndarray, np.ndarray]:
        """Raw per-step NIS ``(n_runs, n_steps)`` (not scaled) and the steps' sample indices."""
        self._check_fitted("R_")
        self.check_applicable(runs)
        nu, S, _, at = self._filter(runs, self.R_)
        return self._nis(nu, S), at

    def _score_channels(self, runs: Runs) -> np.ndarray:
        self._check_fitted("R_")
        nu, S, _, at = self._filter(runs, self.R_)
        nis = self._nis(nu, S) / self.nis_scale_
        diag = np.diagonal(S, axis1=2, axis2=3)
        per = nu ** 2 / diag / self.nis_scale_
        steps = np.concatenate([nis[..., None], per], axis=2)
        n_win = max(1, int(round(self.window_s / (at[1] - at[0] if at.size > 1 else 1) / runs.dt_s)))
        csum = np.nancumsum(steps, axis=1)
        csum = np.concatenate([np.zeros_like(csum[:, :1]), csum], axis=1)
        lo = np.maximum(np.arange(at.size) + 1 - n_win, 0)
        win = (csum[:, np.arange(at.size) + 1] - csum[:, lo]) / (np.arange(at.size) + 1 - lo)[None, :, None]
        win[~np.isfinite(steps)] = np.nan
        out = hold(win, at, runs.time_s.shape[0], fill=np.nan)
        # after a divergence, hold() repeats the last NaN-free value: restore NaN there
        n_valid = np.where(runs.ok, runs.time_s.shape[0],
                           np.searchsorted(runs.time_s, np.nan_to_num(runs.labels["diverged_at_s"],
                                                                      nan=np.inf)))
        out[np.arange(out.shape[1])[None, :] >= n_valid[:, None]] = np.nan
        return out

    def _combine(self, channel_scores: np.ndarray) -> np.ndarray:
        return channel_scores[:, :, 0]


class Ekf(_KalmanBase):
    """Extended Kalman filter (filterpy ``ExtendedKalmanFilter``) with the NIS test.

    See :class:`_KalmanBase` for the parameters and the module docstring for the model.
    """

    name = "ekf"
    summary = "EKF on the plant model (3.6) + disturbance states, windowed NIS chi-square test"

    def _make_filter(self, c, dt, nsub, H):
        f = _PlantEKF(dim_x=N_X, dim_z=H.shape[0])
        f.setup(c, dt, nsub, H)
        return f

    def _update(self, f, z, H) -> bool:
        try:
            f.update(z, HJacobian=f.h_jacobian, Hx=f.h_x)
        except np.linalg.LinAlgError:  # a singular innovation covariance: the filter has lost the run
            return False
        return bool(np.isfinite(f.x).all())


class Ukf(_KalmanBase):
    """Unscented Kalman filter (filterpy ``UnscentedKalmanFilter``, Merwe sigma points).

    Parameters
    ----------
    alpha, beta, kappa : float, default 0.5, 2.0, 0.0
        ``MerweScaledSigmaPoints`` parameters [4]_.
    **kwargs
        See :class:`_KalmanBase`.
    """

    name = "ukf"
    summary = "UKF on the plant model (3.6) + disturbance states, windowed NIS chi-square test"

    def __init__(self, *, alpha: float = 0.5, beta: float = 2.0, kappa: float = 0.0, **kwargs) -> None:
        super().__init__(**kwargs)
        self.alpha = alpha
        self.beta = beta
        self.kappa = kappa

    def _make_filter(self, c, dt, nsub, H):
        idx = np.argmax(H, axis=1)
        points = _MerwePoints(N_X, alpha=self.alpha, beta=self.beta, kappa=self.kappa)
        f = _PlantUKF(dim_x=N_X, dim_z=H.shape[0], dt=dt, points=points,
                      fx=lambda x, dt, u=0.0: transition(x, u, c, dt, nsub), hx=lambda x: x[idx])
        f.setup(c, nsub)
        return f

    def _update(self, f, z, H) -> bool:
        try:
            f.update(z)
        except np.linalg.LinAlgError:
            return False
        return bool(np.isfinite(f.x).all())
