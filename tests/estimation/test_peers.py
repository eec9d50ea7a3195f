"""Analytic cases of the peer estimators from the literature: FOAW, Levant, Kalman, least squares.

Every tolerance is derived from the estimator's parameters or from float rounding, or is a
measured settled value (said so where it is); each case is built so that a wrong estimator fails.
"""

from __future__ import annotations

import math
from fractions import Fraction

import numpy as np
import pytest

from estimation import ConfigError, EstimatorSetup, Sample, SampleBlock
from estimation.finite_difference import EncoderDifference
from estimation.foaw import Foaw, FoawParams
from estimation.kalman import KalmanCA, KalmanCAParams, KalmanCV, KalmanCVParams
from estimation.least_squares import LeastSquares, LeastSquaresParams
from estimation.levant import Levant, LevantParams

DT = 1e-3
DELTA = 2 * math.pi / 4096
SCALE = DELTA / DT  # one count per tick in rad/s
EPS = np.finfo(float).eps

#: Every peer, with the parameters its cases are run with (defaults unless named).
PEERS = {
    "foaw-end": (Foaw, None),
    "foaw-best": (Foaw, FoawParams(fit="best")),
    "levant": (Levant, None),
    "kalman-cv": (KalmanCV, None),
    "kalman-ca": (KalmanCA, None),
    "ls-1": (LeastSquares, None),
    "ls-2": (LeastSquares, LeastSquaresParams(degree=2)),
}


def make(key: str, setup: EstimatorSetup):
    cls, params = PEERS[key]
    return cls(setup, params)


def block(counts) -> SampleBlock:
    counts = np.asarray(counts, dtype=np.int64)
    n = len(counts)
    return SampleBlock(t_s=np.arange(n) * DT, counts=counts, current_A=np.zeros(n), voltage_V=np.zeros(n))


def slow_ramp(seed: int = 7, n: int = 3000) -> tuple[np.ndarray, float]:
    """0.2 rev/s (0.82 counts per tick) with a random phase, quantised by floor: counts and speed."""
    speed = 2 * math.pi * 0.2
    phase = np.random.default_rng(seed).uniform(0.0, DELTA)
    angle = speed * np.arange(n) * DT + phase
    return np.floor(angle / DELTA).astype(np.int64), speed


# --------------------------------------------------------------------------------------------
# contract (until the classes are registered and test_contract.py runs over them)


@pytest.mark.parametrize("key", PEERS)
def test_contract_before_registration(key, setup, noisy_block):
    rows = list(zip(*noisy_block.rows(), strict=True))
    est = make(key, setup)
    looped = [est.update(Sample(t_s=t, counts=c, current_A=i, voltage_V=v)) for t, c, i, v, *_ in rows]
    assert all(type(w) is float for w in looped)
    np.testing.assert_array_equal(make(key, setup).estimate(noisy_block), looped)
    np.testing.assert_array_equal(est.estimate(noisy_block), looped)  # estimate resets first
    est.reset()
    again = [est.update(Sample(t_s=t, counts=c)) for t, c, *_ in rows]
    np.testing.assert_array_equal(again, looped)


# --------------------------------------------------------------------------------------------
# every peer: a still shaft and a quantised slow ramp


@pytest.mark.parametrize("key", PEERS)
@pytest.mark.parametrize("count", [0, 1234, -987_654_321])
def test_constant_counts_give_exactly_zero(setup, key, count):
    """No motion: every peer's arithmetic cancels exactly (integer differences, or e = y - x0 = 0)."""
    w = make(key, setup).estimate(block(np.full(500, count)))
    assert np.all(w == 0.0)


def _slow_ramp_rms(est) -> tuple[float, float]:
    counts, speed = slow_ramp()
    warm = 200  # 0.2 s, past every peer's transient and window
    fd = np.diff(counts) * DELTA / DT
    w = est.estimate(block(counts))
    rms = float(np.sqrt(np.mean((w[warm:] - speed) ** 2)))
    rms_fd = float(np.sqrt(np.mean((fd[warm - 1:] - speed) ** 2)))
    return rms, rms_fd


@pytest.mark.parametrize("key", [k for k in PEERS if k != "levant"])
def test_quantised_slow_ramp_beats_the_finite_difference(setup, key):
    rms, rms_fd = _slow_ramp_rms(make(key, setup))
    assert rms < rms_fd


@pytest.mark.parametrize("c", [2000.0, None])
def test_levant_on_the_quantised_slow_ramp_is_the_finite_difference(setup, c):
    """At C = 2000 rad/s^2 (and the default) the quantised ramp's second differences (0 or 1 count)
    stay inside alpha T^2 (1.43 counts at C = 2000): the implicit differentiator stays in its sliding
    set, where z1 is the backward difference, so it neither loses to nor beats the finite difference:
    it is the same number, bit for bit."""
    counts, _ = slow_ramp()
    params = None if c is None else LevantParams(accel_bound_rad_s2=c)
    w = Levant(setup, params).estimate(block(counts))
    np.testing.assert_array_equal(w, EncoderDifference(setup).estimate(block(counts)))


def test_levant_with_a_small_acceleration_bound_beats_the_finite_difference(setup):
    """With C = 500 rad/s^2 (alpha T^2 = 0.36 count) the quantisation's one-count second differences
    are beyond the bound: the estimate moves by alpha T = 0.55 rad/s per tick instead of a count's
    1.53 rad/s, and its error is below the finite difference's (measured 0.25 against 0.59 rad/s rms);
    the price is a C that no longer bounds the device's acceleration."""
    rms, rms_fd = _slow_ramp_rms(Levant(setup, LevantParams(accel_bound_rad_s2=500.0)))
    assert rms < rms_fd


# --------------------------------------------------------------------------------------------
# FOAW


def foaw_reference(counts, n_max: int, nb: float, fit: str, through_newest: bool = False) -> np.ndarray:
    """The definition, directly, in rad: grow n while every sample is within d of the line."""
    y = np.asarray(counts, dtype=float) * DELTA
    d = nb * DELTA
    out = np.zeros(len(y))
    for k in range(1, len(y)):
        slope = 0.0
        for n in range(1, min(n_max, k) + 1):
            t = np.arange(-n, 1) * DT
            win = y[k - n:k + 1]
            if fit == "end":
                b = (win[-1] - win[0]) / (n * DT)
                line = win[-1] + b * t
            else:
                b, c0 = np.polyfit(t, win, 1)
                line = win[-1] + b * t if through_newest else c0 + b * t
            if n > 1 and np.any(np.abs(win - line) > d):
                break
            slope = b
        out[k] = slope
    return out


def foaw_end_reference_exact(counts, n_max: int, nb_twice: int) -> np.ndarray:
    """End-fit with ``nb = nb_twice / 2`` in exact integers (ties, a sample at exactly d, are inside):
    ``|n (c[k-j] - c[k]) + j (c[k] - c[k-n])| <= nb n``, times 2."""
    c = np.asarray(counts, dtype=np.int64)
    out = np.zeros(len(c))
    for k in range(1, len(c)):
        best = (1, c[k] - c[k - 1])
        for n in range(2, min(n_max, k) + 1):
            j = np.arange(1, n)
            resid2 = 2 * (n * (c[k - j] - c[k]) + j * (c[k] - c[k - n]))
            if np.any(np.abs(resid2) > nb_twice * n):
                break
            best = (n, c[k] - c[k - n])
        out[k] = SCALE * (best[1] / best[0])
    return out


@pytest.mark.parametrize("fit", ["end", "best"])
@pytest.mark.parametrize("counts_per_tick", [1, 3, -7])
def test_foaw_on_a_ramp_is_the_finite_difference_bit_for_bit(setup, fit, counts_per_tick):
    """Every window fits a ramp of whole counts; its slope s_n / n is the integer step exactly."""
    b = block(counts_per_tick * np.arange(300) + 12345)
    w = Foaw(setup, FoawParams(fit=fit)).estimate(b)
    np.testing.assert_array_equal(w, EncoderDifference(setup).estimate(b))


@pytest.mark.parametrize("fit", ["end", "best"])
@pytest.mark.parametrize("n", [2, 3, 7, 16])
def test_foaw_stops_before_the_first_window_that_breaks_the_bound(setup, fit, n):
    """A quantised line of 0.8192 counts/tick fits every window within d = 1 count (a point of a
    digital line is less than a count from any chord and, here, from the least-squares line). Moving
    the sample n ticks back by 12 counts breaks window n (its residual exceeds 12 (1 - leverage) - 1
    >= 1), so the estimate is the slope of window n - 1, distinct from its neighbours'."""
    nb = 1.0
    k = 100
    base = np.floor(0.8192 * np.arange(k + 1) + 0.3).astype(np.int64)
    params = FoawParams(window_max=16, noise_bound_counts=nb, fit=fit)
    clean = Foaw(setup, params).estimate(block(base))
    assert clean[k] == pytest.approx(foaw_reference(base[k - 20:], 16, nb, fit)[-1], rel=1e-12)

    def slope(c, m):  # slope of window m at tick k, per the definition, in rad/s
        t = np.arange(-m, 1) * DT
        y = c[k - m:] * DELTA
        return (y[-1] - y[0]) / (m * DT) if fit == "end" else np.polyfit(t, y, 1)[0]

    assert clean[k] == pytest.approx(slope(base, 16), rel=1e-12)  # all 16 windows fit
    moved = base.copy()
    moved[k - n] += 12
    w = Foaw(setup, params).estimate(block(moved))
    assert w[k] == pytest.approx(slope(moved, n - 1), rel=1e-12)
    assert w[k] == pytest.approx(foaw_reference(moved[k - 20:], 16, nb, fit)[-1], rel=1e-12)
    # the answer tells the windows apart (far above rounding): neither the clean run's slope nor
    # the broken window's
    assert abs(w[k] - clean[k]) > 1e-5
    assert abs(w[k] - slope(moved, n)) > 1e-5


def test_foaw_end_fit_stops_at_the_first_rejection_not_the_largest_fit(setup):
    """Counts 0 0 0 1 1 1: windows 1 and 2 fit, window 3 does not (its line passes 2/3 count from
    the sample two back), windows 4 and 5 fit again. The estimate is window 2's slope, 0."""
    counts = [0, 0, 0, 1, 1, 1]
    w = Foaw(setup, FoawParams(window_max=5)).estimate(block(counts))
    assert w[-1] == 0.0
    assert foaw_reference(counts, 5, 0.5, "end")[-1] == 0.0
    # window 5 alone fits: slope 1/5 count per tick
    y = np.array(counts) * DELTA
    line = y[-1] + (y[-1] - y[0]) / 5 * np.arange(-5, 1)
    assert np.all(np.abs(y - line) <= 0.5 * DELTA)


def test_foaw_end_and_best_fit_differ_as_their_definitions_do(setup):
    """Counts 0 0 0 0 1 2, window_max 5, d = 0.8 count (no sample within 0.1 count of d):

    * end-fit: windows 1..3 fit, window 4's line passes 1 count from the sample 3 back: slope
      2/3 count per tick;
    * best-fit (the paper's least-squares line through the samples' mean): all 5 windows fit,
      slope sum (5 - 2i) y[k-i] / 35 = 13/35;
    * the least-squares slope drawn through y[k] (what some implementations do) would stop at
      window 3, slope 7/10; that is not what is implemented.
    """
    counts = [0, 0, 0, 0, 1, 2]
    end = Foaw(setup, FoawParams(window_max=5, noise_bound_counts=0.8, fit="end")).estimate(block(counts))
    best = Foaw(setup, FoawParams(window_max=5, noise_bound_counts=0.8, fit="best")).estimate(block(counts))
    assert end[-1] == pytest.approx(SCALE * 2 / 3, rel=1e-15)
    assert best[-1] == pytest.approx(SCALE * 13 / 35, rel=1e-15)
    np.testing.assert_allclose(end, foaw_reference(counts, 5, 0.8, "end"), rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(best, foaw_reference(counts, 5, 0.8, "best"), rtol=1e-12, atol=1e-12)
    assert foaw_reference(counts, 5, 0.8, "best", through_newest=True)[-1] == pytest.approx(SCALE * 0.7, rel=1e-12)


@pytest.mark.parametrize("fit", ["end", "best"])
@pytest.mark.parametrize(("n_max", "nb"), [(8, 0.4567), (16, 0.7321), (4, 1.2917)])
def test_foaw_matches_its_definition_on_a_noisy_run(setup, noisy_block, fit, n_max, nb):
    """Against the direct numpy definition on 800 quantised ticks. A residual in counts is a fraction
    of denominator n (end-fit) or n (n+1) (n+2) (best-fit); nb is at least 1e-6 count from every such
    fraction, so no sample lies at (nearly) d and float residuals decide as exact ones do."""
    for n in range(1, n_max + 1):
        for den in (n, n * (n + 1) * (n + 2)):
            assert abs(nb * den - round(nb * den)) / den > 1e-6
    counts = noisy_block.counts[:800]
    w = Foaw(setup, FoawParams(window_max=n_max, noise_bound_counts=nb, fit=fit)).estimate(block(counts))
    np.testing.assert_allclose(w, foaw_reference(counts, n_max, nb, fit), rtol=1e-9, atol=1e-9)


def test_foaw_end_fit_counts_a_sample_at_exactly_d_as_inside(setup, noisy_block):
    """Default d = 0.5 count: ties are frequent on whole counts; an exact integer reference decides them."""
    counts = noisy_block.counts[:1500]
    w = Foaw(setup).estimate(block(counts))
    np.testing.assert_array_equal(w, foaw_end_reference_exact(counts, 16, 1))


@pytest.mark.parametrize("nb", [2 / 3, 0.7])
def test_foaw_end_fit_is_exact_for_a_bound_that_is_not_dyadic(setup, nb):
    """The window tests are exact in integers for any d (the float's own value, a ratio P / Q): on a
    quantised 1/3 count per tick, residuals of exactly 1/3 and 2/3 count are everywhere, and the float
    2/3 lies just below 2/3, so those samples are outside; a Fraction reference decides the same at
    every tick (the earlier float tests of rounded bounds differed on 498 of these 1500 ticks at
    d = 2/3, on 33 at d = 0.7)."""
    c = np.floor(np.arange(1500) / 3 + np.random.default_rng(5).uniform(-0.3, 0.3, 1500)).astype(np.int64)
    w = Foaw(setup, FoawParams(noise_bound_counts=nb)).estimate(block(c))
    d = Fraction(nb)
    c = c.tolist()
    expected = [0.0]
    for k in range(1, len(c)):
        best = (1, c[k] - c[k - 1])
        for n in range(2, min(16, k) + 1):
            if any(abs(Fraction(n * (c[k - j] - c[k]) + j * (c[k] - c[k - n]), n)) > d for j in range(1, n)):
                break
            best = (n, c[k] - c[k - n])
        expected.append(SCALE * (best[1] / best[0]))
    np.testing.assert_array_equal(w, expected)


def test_foaw_best_and_end_fit_differ_on_the_slow_ramp(setup):
    counts, _ = slow_ramp()
    end = Foaw(setup).estimate(block(counts))
    best = Foaw(setup, FoawParams(fit="best")).estimate(block(counts))
    assert np.mean(end != best) > 0.5


def test_foaw_holds_zero_until_two_samples(setup):
    est = Foaw(setup)
    assert est.update(Sample(counts=50)) == 0.0
    assert est.update(Sample(counts=52)) == 2 * SCALE


@pytest.mark.parametrize(
    ("kwargs", "key"),
    [({"window_max": 0}, "window_max"), ({"window_max": 4.0}, "window_max"),
     ({"noise_bound_counts": -0.1}, "noise_bound_counts"), ({"noise_bound_counts": math.nan}, "noise_bound_counts"),
     ({"fit": "middle"}, "fit")],
)
def test_foaw_bad_params_name_the_field(kwargs, key):
    with pytest.raises(ConfigError, match=rf"^{key} = "):
        FoawParams(**kwargs)


# --------------------------------------------------------------------------------------------
# Levant


@pytest.mark.parametrize("counts_per_tick", [10, -3])
def test_levant_is_exact_on_a_ramp_once_converged(setup, counts_per_tick):
    """From rest, z1 climbs by alpha T per tick (1.1 C T = 2.2 rad/s at C = 2000) until it has caught
    the slope (15.3 rad/s at 10 counts per tick: not after 3 ticks); from then on the ramp's second
    difference is 0 and the differentiator is exact, bit for bit, to the last tick."""
    c = 2000.0
    v = counts_per_tick * SCALE
    w = Levant(setup, LevantParams(accel_bound_rad_s2=c)).estimate(block(counts_per_tick * np.arange(1000) + 77))
    assert np.all(w[50:] == v)
    k = np.arange(1000)
    assert np.all(np.abs(w) <= 1.1 * c * k * DT * (1 + 1e-12))
    if abs(v) > 3 * 1.1 * c * DT:
        assert abs(w[3]) < abs(v) - 1.0


@pytest.mark.parametrize("c", [2000.0, 6e4])
def test_levant_on_a_parabola_within_its_bound_lags_by_c_t_over_2(setup, c):
    """counts k (k+1) / 2: f'' = delta / T^2 = 1534 rad/s^2 <= C, so the second difference (one count)
    is inside alpha T^2 from the first tick on: the estimate is the backward difference, delta k / T,
    and lags the derivative delta (k + 1/2) / T by f'' T / 2 = 0.767 rad/s <= C T / 2, at every tick."""
    k = np.arange(1000)
    w = Levant(setup, LevantParams(accel_bound_rad_s2=c)).estimate(block(k * (k + 1) // 2))
    accel = DELTA / DT**2
    np.testing.assert_array_equal(w, SCALE * k)
    np.testing.assert_allclose(SCALE * (k[1:] + 0.5) - w[1:], accel * DT / 2, rtol=1e-9)
    assert accel * DT / 2 <= c * DT / 2


def test_levant_on_a_parabola_beyond_its_bound_slews_at_alpha(setup):
    """Either side of the threshold: at C = 1000 rad/s^2, alpha = 1100 < f'' = 1534 rad/s^2. Every
    tick's second difference (one count) is beyond alpha T^2 (0.72 count): the estimate rises by
    exactly alpha T per tick, z1 = alpha k T (to rounding), and falls behind the derivative by
    (f'' - alpha) k T + f'' T / 2 (434 rad/s after 1 s)."""
    c = 1000.0
    k = np.arange(1000)
    w = Levant(setup, LevantParams(accel_bound_rad_s2=c)).estimate(block(k * (k + 1) // 2))
    accel, alpha = DELTA / DT**2, 1.1 * c
    np.testing.assert_allclose(w, alpha * DT * k, rtol=1e-12, atol=1e-12)
    assert SCALE * (k[-1] + 0.5) - w[-1] == pytest.approx((accel - alpha) * k[-1] * DT + accel * DT / 2, rel=1e-9)
    assert SCALE * (k[-1] + 0.5) - w[-1] > 400.0


def levant_reference(counts, c: float) -> np.ndarray:
    """The implicit Euler step solved numerically: sigma = z0[k] - f[k] is the root of
    sigma + (alpha T^2 + lambda T |sigma|^(1/2)) sign(sigma) = xi (monotone in sigma) when |xi| > alpha T^2,
    and 0 otherwise; then z1 -= T alpha s and z0 = f + sigma. In rad and seconds, by bisection."""
    lam, alpha = 1.5 * math.sqrt(c), 1.1 * c
    f = np.asarray(counts, dtype=float) * DELTA
    z0, z1 = f[0], 0.0
    out = [0.0]
    for fk in f[1:]:
        xi = z0 + DT * z1 - fk
        if abs(xi) <= alpha * DT**2:
            z1 = (fk - z0) / DT
            z0 = fk
        else:
            s = math.copysign(1.0, xi)
            lo, hi = 0.0, abs(xi)  # |sigma| in [0, |xi| - alpha T^2]
            for _ in range(200):
                mid = 0.5 * (lo + hi)
                if mid + alpha * DT**2 + lam * DT * math.sqrt(mid) > abs(xi):
                    hi = mid
                else:
                    lo = mid
            z1 -= DT * alpha * s
            z0 = fk + s * 0.5 * (lo + hi)
        out.append(z1)
    return np.array(out)


@pytest.mark.parametrize("c", [500.0, 2000.0, 6e4])
def test_levant_is_the_implicit_euler_step_of_its_equations(setup, noisy_block, c):
    """Against the implicit equations solved by bisection in rad and seconds, on the noisy sweep (out
    of the sliding set on 64 % of its ticks at C = 500, 0.4 % at 2000, never at 6e4). They part by
    rounding only (the module works in counts): measured at most 5e-12 rad/s; a wrong branch or root
    would part them by alpha T, 0.55 rad/s or more."""
    w = Levant(setup, LevantParams(accel_bound_rad_s2=c)).estimate(noisy_block)
    np.testing.assert_allclose(w, levant_reference(noisy_block.counts, c), rtol=0, atol=1e-9)


def test_levant_rejects_a_jump_beyond_its_bound(setup):
    """A one-tick encoder glitch of 200 counts (0.31 rad) is far beyond what C = 6e4 rad/s^2 allows
    in a tick (alpha T^2 = 43 counts): the finite difference jumps by 307 rad/s and back, the
    differentiator's estimate by alpha T = 66 rad/s per tick at most."""
    counts = np.full(200, 5000)
    counts[100] += 200
    w = Levant(setup).estimate(block(counts))
    fd = EncoderDifference(setup).estimate(block(counts))
    alpha = 1.1 * 6e4
    assert np.max(np.abs(fd)) == pytest.approx(200 * SCALE)
    assert np.max(np.abs(np.diff(w))) <= alpha * DT * (1 + 1e-12)
    assert np.max(np.abs(w)) <= alpha * DT * (1 + 1e-12)


@pytest.mark.parametrize(
    ("kwargs", "key"),
    [({"accel_bound_rad_s2": 0.0}, "accel_bound_rad_s2"), ({"accel_bound_rad_s2": math.inf}, "accel_bound_rad_s2"),
     ({"accel_bound_rad_s2": "fast"}, "accel_bound_rad_s2")],
)
def test_levant_bad_params_name_the_field(kwargs, key):
    with pytest.raises(ConfigError, match=rf"^{key} = "):
        LevantParams(**kwargs)


# --------------------------------------------------------------------------------------------
# Kalman


def _cv_model(q: float):
    f = np.array([[1.0, DT], [0.0, 1.0]])
    qm = q * np.array([[DT**3 / 3, DT**2 / 2], [DT**2 / 2, DT]])
    return f, qm, np.diag([DELTA**2 / 12, 1e3**2])


def _ca_model(q: float):
    f = np.array([[1.0, DT, DT**2 / 2], [0.0, 1.0, DT], [0.0, 0.0, 1.0]])
    qm = q * np.array([[DT**5 / 20, DT**4 / 8, DT**3 / 6], [DT**4 / 8, DT**3 / 3, DT**2 / 2],
                       [DT**3 / 6, DT**2 / 2, DT]])
    return f, qm, np.diag([DELTA**2 / 12, 1e3**2, 1e5**2])


def kalman_reference(counts, f, qm, p0) -> np.ndarray:
    """Matrix-form Kalman filter in rad and seconds, started like the module's."""
    r = DELTA**2 / 12
    y = np.asarray(counts, dtype=float) * DELTA
    x = np.zeros(f.shape[0])
    x[0] = y[0]
    p = p0.copy()
    out = [0.0]
    for yk in y[1:]:
        x = f @ x
        p = f @ p @ f.T + qm
        s = p[0, 0] + r
        k = p[:, 0] / s
        x = x + k * (yk - x[0])
        p = p - np.outer(k, k) * s
        out.append(x[1])
    return np.array(out)


def steady_gain(f, qm) -> np.ndarray:
    """Steady Kalman gain by iterating the Riccati equation to its fixed point."""
    r = DELTA**2 / 12
    p = np.eye(f.shape[0])
    for _ in range(20000):
        pp = f @ p @ f.T + qm
        k = pp[:, 0] / (pp[0, 0] + r)
        p_new = pp - np.outer(k, pp[0])
        if np.allclose(p_new, p, rtol=1e-15, atol=0.0):
            break
        p = p_new
    return k


@pytest.mark.parametrize(("cls", "model", "q"), [(KalmanCV, _cv_model, 10.0), (KalmanCA, _ca_model, 1e5)])
def test_kalman_matches_a_matrix_kalman_filter(setup, noisy_block, cls, model, q):
    """The written-out filter (in counts and ticks) against numpy matrices (in rad and s); they part
    by rounding only, largest in the first ticks where P (1e6 rad^2/s^2) cancels down to 1e-7."""
    w = cls(setup).estimate(noisy_block)
    np.testing.assert_allclose(w, kalman_reference(noisy_block.counts, *model(q)), rtol=1e-9, atol=1e-8)


@pytest.mark.parametrize(("cls", "model", "q"), [(KalmanCV, _cv_model, 10.0), (KalmanCA, _ca_model, 1e5)])
def test_kalman_gain_table_is_the_riccati_recursion(setup, cls, model, q):
    """The precomputed gains are those of the per-tick covariance recursion in numpy matrices (in rad
    and s: K1 in 1/s, K2 in 1/s^2), tick by tick (to 1e-9: the early ticks cancel P from 1e6 rad^2/s^2
    to 1e-7), and the table ends on the Riccati fixed point, the steady gain (to 1e-10); its length,
    57 and 135 ticks at the defaults, is a transient of well under the 0.1 s and 0.2 s these filters
    take to narrow to their steady state."""
    est = cls(setup)
    f, qm, p0 = model(q)
    r = DELTA**2 / 12
    units = np.array([1.0, 1.0 / DT, 1.0 / DT**2])[: f.shape[0]]
    p = p0.copy()
    for gains in est.gain_table:
        p = f @ p @ f.T + qm
        k = p[:, 0] / (p[0, 0] + r)
        p = p - np.outer(k, p[0])
        np.testing.assert_allclose(np.array(gains) * units, k, rtol=1e-9)
    np.testing.assert_allclose(np.array(est.gain_table[-1]) * units, steady_gain(f, qm), rtol=1e-10)
    assert len(est.gain_table) < (100 if cls is KalmanCV else 200)


@pytest.mark.parametrize("cls", [KalmanCV, KalmanCA])
@pytest.mark.parametrize("counts_per_tick", [1, 3, -7])
def test_kalman_settles_on_a_ramp(setup, cls, counts_per_tick):
    """A ramp is in both models, so the error decays to rounding: measured below 1e-12 rad/s after
    100 ticks (the closed-loop poles at the steady gains are 0.71 for CV, 0.87 for CA, and the early
    high gains are faster still). Bound: 1e-9 rad/s, above the rounding of the state, a few eps |c|
    delta / T (< 1e-11 rad/s at the 14000 counts reached here)."""
    w = cls(setup).estimate(block(counts_per_tick * np.arange(2000)))
    assert np.max(np.abs(w[100:] - counts_per_tick * SCALE)) < 1e-9


def test_kalman_ca_has_no_steady_error_on_a_constant_acceleration(setup):
    """counts k (k+1) / 2: a = delta / T^2 = 1534 rad/s^2, true speed delta (k + 1/2) / T (3000 rad/s
    by the end). The CA model holds it exactly; after 0.2 s the error is rounding, measured
    < 1e-13 of the speed (the angle reaches 3000 rad)."""
    k = np.arange(2000)
    w = KalmanCA(setup).estimate(block(k * (k + 1) // 2))
    np.testing.assert_allclose(w[200:], SCALE * (k[200:] + 0.5), rtol=1e-11)


def test_kalman_cv_lags_a_constant_acceleration_by_its_steady_gain(setup):
    """The steady error fixed point e = (I - K H)(F e + g), g = [a T^2/2, a T], gives a speed lag of
    a (K0 / K1 - T / 2), with K the Riccati fixed point (K1 in 1/s): 3.88 rad/s for a = 1534 rad/s^2."""
    k = np.arange(1500)
    w = KalmanCV(setup).estimate(block(k * (k + 1) // 2))
    a = DELTA / DT**2
    gain = steady_gain(*_cv_model(10.0)[:2])
    lag = a * (gain[0] / gain[1] - DT / 2)
    assert lag == pytest.approx(3.884, rel=1e-3)
    np.testing.assert_allclose(SCALE * (k[500:] + 0.5) - w[500:], lag, rtol=1e-6)


def test_kalman_process_noise_trades_lag_for_noise(setup):
    """Ten times q: a wider bandwidth, so a smaller lag on the parabola and more noise on the slow ramp."""
    k = np.arange(1500)
    par = block(k * (k + 1) // 2)
    counts, speed = slow_ramp()
    lag, rms = [], []
    for q in (10.0, 100.0):
        est = KalmanCV(setup, KalmanCVParams(process_noise_rad2_s3=q))
        lag.append(SCALE * (k[-1] + 0.5) - est.estimate(par)[-1])
        rms.append(np.sqrt(np.mean((est.estimate(block(counts))[200:] - speed) ** 2)))
    assert lag[1] < lag[0] and rms[1] > rms[0]


@pytest.mark.parametrize(
    ("make_params", "key"),
    [(lambda: KalmanCVParams(process_noise_rad2_s3=0.0), "process_noise_rad2_s3"),
     (lambda: KalmanCVParams(process_noise_rad2_s3=-1.0), "process_noise_rad2_s3"),
     (lambda: KalmanCAParams(process_noise_rad2_s5=0.0), "process_noise_rad2_s5"),
     (lambda: KalmanCAParams(process_noise_rad2_s5=math.nan), "process_noise_rad2_s5")],
)
def test_kalman_bad_params_name_the_field(make_params, key):
    with pytest.raises(ConfigError, match=rf"^{key} = "):
        make_params()


# --------------------------------------------------------------------------------------------
# least squares


def ls_weights(length: int, degree: int) -> np.ndarray:
    """d/dt at the newest sample of the least-squares polynomial, as FIR weights (newest first), rad/s per count."""
    x = -np.arange(length, dtype=float)
    v = np.vander(x, degree + 1, increasing=True)
    return np.linalg.pinv(v)[1] * SCALE


@pytest.mark.parametrize("degree", [1, 2])
@pytest.mark.parametrize("window", [3, 15, 40])
def test_least_squares_weights_are_the_polynomial_fit(setup, degree, window):
    est = LeastSquares(setup, LeastSquaresParams(window=window, degree=degree))
    np.testing.assert_allclose(est.fir_weights, ls_weights(window, degree), rtol=1e-9, atol=1e-12)


@pytest.mark.parametrize("degree", [1, 2])
def test_least_squares_update_is_the_fir_filter(setup, noisy_block, degree):
    """The sliding power sums give the dot product of the weights with the window, including while
    it fills (the weights of the m samples seen, degree min(p, m - 1))."""
    window = 15
    w = LeastSquares(setup, LeastSquaresParams(window=window, degree=degree)).estimate(noisy_block)
    c = noisy_block.counts.astype(float)
    expected = np.zeros(len(c))
    for k in range(1, len(c)):
        m = min(k + 1, window)
        h = ls_weights(m, min(degree, m - 1))
        expected[k] = h @ (c[k::-1][:m] - c[k])  # relative counts: the weights sum to zero
    np.testing.assert_allclose(w, expected, rtol=1e-9, atol=1e-9)


@pytest.mark.parametrize("degree", [1, 2])
@pytest.mark.parametrize("counts_per_tick", [1, 3, -7])
def test_least_squares_on_a_ramp_is_the_finite_difference_bit_for_bit(setup, degree, counts_per_tick):
    """Integer sums and an exact rational slope: (G . S) / D is the integer step exactly."""
    b = block(counts_per_tick * np.arange(300) + 10**9)
    w = LeastSquares(setup, LeastSquaresParams(degree=degree)).estimate(b)
    np.testing.assert_array_equal(w, EncoderDifference(setup).estimate(b))


def test_least_squares_degree_2_is_exact_on_a_parabola(setup):
    """counts k (k+1) / 2, speed delta (k + 1/2) / T: exact from the third sample on (one rounding)."""
    k = np.arange(400)
    w = LeastSquares(setup, LeastSquaresParams(degree=2)).estimate(block(k * (k + 1) // 2))
    np.testing.assert_allclose(w[2:], SCALE * (k[2:] + 0.5), rtol=2 * EPS)


@pytest.mark.parametrize("window", [2, 15, 31])
def test_least_squares_degree_1_lags_a_parabola_by_half_its_window(setup, window):
    """The regression slope of a parabola is its derivative at the window's centre: a lag of exactly
    a (L - 1) T / 2 once the window is full."""
    k = np.arange(400)
    w = LeastSquares(setup, LeastSquaresParams(window=window)).estimate(block(k * (k + 1) // 2))
    a = DELTA / DT**2
    expected = SCALE * (k + 0.5) - a * (window - 1) * DT / 2
    np.testing.assert_allclose(w[window - 1:], expected[window - 1:], rtol=4 * EPS)


@pytest.mark.parametrize(
    ("kwargs", "key"),
    [({"degree": 3}, "degree"), ({"degree": 0}, "degree"), ({"window": 1}, "window"),
     ({"window": 2, "degree": 2}, "window"), ({"window": 15.0}, "window")],
)
def test_least_squares_bad_params_name_the_field(kwargs, key):
    with pytest.raises(ConfigError, match=rf"^{key} = "):
        LeastSquaresParams(**kwargs)
