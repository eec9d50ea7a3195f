"""Analytic cases of the estimators, with tolerances derived from the arithmetic or the physics."""

from __future__ import annotations

import math

import numpy as np
import pytest

from estimation import (
    ConfigError,
    CurrentModelParams,
    EncoderFilteredParams,
    EncoderWindowParams,
    EstimatorSetup,
    LowPass,
    SampleBlock,
    make_estimator,
)

DT = 1e-3
DELTA = 2 * math.pi / 4096


def block(counts=None, current=None, voltage=None, n=None, dt=DT) -> SampleBlock:
    n = n or len(next(x for x in (counts, current, voltage) if x is not None))
    z = np.zeros(n)
    return SampleBlock(
        t_s=np.arange(n) * dt,
        counts=np.asarray(counts if counts is not None else np.zeros(n), dtype=np.int64),
        current_A=np.asarray(current if current is not None else z, dtype=float),
        voltage_V=np.asarray(voltage if voltage is not None else z, dtype=float),
    )


@pytest.mark.parametrize("counts_per_tick", [1, 3, -7])
def test_finite_difference_of_a_ramp_is_exact(setup, counts_per_tick):
    b = block(counts=counts_per_tick * np.arange(500))
    w = make_estimator("encoder", setup).estimate(b)
    assert w[0] == 0.0
    # (c[k] - c[k-1]) delta / T with integer counts: exact up to one float rounding
    np.testing.assert_allclose(w[1:], counts_per_tick * DELTA / DT, rtol=1e-15)


def test_window_of_a_ramp_is_exact_once_full(setup):
    b = block(counts=2 * np.arange(100))
    w = make_estimator("encoder-window", setup).estimate(b)
    np.testing.assert_allclose(w[1:], 2 * DELTA / DT, rtol=1e-12)


def test_window_is_the_difference_over_n_ticks(setup):
    """15 ms window at 1 kHz: (x[k] - x[k-15]) / 15 T, a step seen for exactly 15 ticks."""
    counts = np.zeros(60, dtype=np.int64)
    counts[30:] = 15
    w = make_estimator("encoder-window", setup, EncoderWindowParams(window_s=0.015)).estimate(block(counts=counts))
    expected = np.zeros(60)
    expected[30:45] = 15 * DELTA / (15 * DT)
    np.testing.assert_allclose(w, expected, rtol=1e-12, atol=1e-12)


def test_window_shorter_than_a_tick_is_refused(setup):
    with pytest.raises(ConfigError, match="window_s"):
        make_estimator("encoder-window", setup, EncoderWindowParams(window_s=0.0004))


@pytest.mark.parametrize("name", ["current", "current-integral", "encoder", "encoder-filtered", "encoder-window"])
def test_constant_input_gives_zero_speed(setup, name):
    """A still motor: constant counts; current i0 with V = R i0 (no back-EMF)."""
    i0 = 0.3
    b = block(counts=np.full(400, 1234), current=np.full(400, i0), voltage=np.full(400, setup.resistance_ohm * i0))
    w = make_estimator(name, setup).estimate(b)
    # V - R i cancels to the rounding of R i0 (about 1e-16 V), i.e. 1e-14 rad/s once divided by K;
    # method 2 differences running integrals of size S = V t, whose rounding (a few eps S) is
    # divided by K T: 16 eps V t / (K T)
    atol = 1e-13
    if name == "current-integral":
        atol = 16 * np.finfo(float).eps * setup.resistance_ohm * i0 * 0.4 / (setup.torque_constant_NmA * DT)
    np.testing.assert_allclose(w[1:], 0.0, atol=atol)


def test_method1_on_exact_signals_of_a_motor_at_speed(setup):
    """V = R i + L di/dt + K w exactly, with a sinusoidal current: method 1 unfiltered returns w
    to within L |i''| T / (2 K), the error of the backward difference for di/dt."""
    R, L, K = setup.resistance_ohm, setup.inductance_H, setup.torque_constant_NmA
    t = np.arange(2000) * DT
    f = 7.0
    i = 0.5 * np.sin(2 * np.pi * f * t)
    didt = 0.5 * 2 * np.pi * f * np.cos(2 * np.pi * f * t)
    w_true = 30.0 + 10.0 * np.sin(2 * np.pi * 2.0 * t)
    v = R * i + L * didt + K * w_true
    est = make_estimator("current", setup, CurrentModelParams(cutoff_Hz=None))
    w = est.estimate(block(current=i, voltage=v, counts=np.zeros(2000)))
    bound = L * 0.5 * (2 * np.pi * f) ** 2 * DT / (2 * K)
    err = np.abs(w[1:] - w_true[1:])
    assert err.max() <= bound * 1.0001
    assert err.max() >= 0.5 * bound  # the bound is tight, so the test can tell a wrong di/dt


def test_method2_differentiated_equals_method1_on_averaged_signals(setup, noisy_block):
    """Trapezoidal integrals then a difference: method 2 is method 1 fed the two-sample means of V and i."""
    raw = CurrentModelParams(cutoff_Hz=None)
    m2 = make_estimator("current-integral", setup, raw).estimate(noisy_block)
    i, v = noisy_block.current_A, noisy_block.voltage_V
    R, L, K = setup.resistance_ohm, setup.inductance_H, setup.torque_constant_NmA
    expected = ((v[1:] + v[:-1]) / 2 - R * (i[1:] + i[:-1]) / 2 - L * np.diff(i) / DT) / K
    np.testing.assert_allclose(m2[1:], expected, rtol=1e-9, atol=1e-9)
    assert m2[0] == 0.0


def test_method2_angle_tracks_the_motor_angle(setup):
    """With exact signals the method's angle is the motor's, up to the trapezoidal rule's error."""
    R, K = setup.resistance_ohm, setup.torque_constant_NmA
    t = np.arange(1000) * DT
    w = 10.0 + 0.0 * t
    i = np.full(1000, 0.05)
    v = R * i + K * w
    est = make_estimator("current-integral", setup, CurrentModelParams(cutoff_Hz=None))
    est.estimate(block(current=i, voltage=v, counts=np.zeros(1000)))
    assert est.angle_rad == pytest.approx(10.0 * t[-1], rel=1e-12)


def test_method2_drift_is_a_constant_bias_not_a_growing_one(setup):
    """A 10 % wrong R: the angle drifts without bound, the speed error stays the constant dR i / K."""
    R, K = setup.resistance_ohm, setup.torque_constant_NmA
    n = 5000
    i = np.full(n, 0.1)
    v = R * i + K * 5.0
    wrong = EstimatorSetup(resistance_ohm=1.1 * R)
    est = make_estimator("current-integral", wrong, CurrentModelParams(cutoff_Hz=None))
    w = est.estimate(block(current=i, voltage=v, counts=np.zeros(n)))
    bias = -0.1 * R * 0.1 / K
    np.testing.assert_allclose(w[1:], 5.0 + bias, rtol=1e-9)
    assert est.angle_rad == pytest.approx((5.0 + bias) * (n - 1) * DT, rel=1e-9)


@pytest.mark.parametrize("order", [1, 2])
def test_lowpass_unit_dc_gain(order):
    f = LowPass(50.0, DT, order)
    y = [f.step(2.5) for _ in range(3000)]
    assert y[-1] == pytest.approx(2.5, rel=1e-9)


@pytest.mark.parametrize("order", [1, 2])
def test_lowpass_half_power_at_cutoff(order):
    """|H| at the cut-off is 1/sqrt(2) for the Butterworth biquad (pre-warped) and close to it for
    the matched first-order pole at fc T = 0.05 (exactly |1 - e^-a| / |e^jw - e^-a|)."""
    fc = 50.0
    f = LowPass(fc, DT, order)
    n = 20000
    x = np.sin(2 * np.pi * fc * np.arange(n) * DT)
    y = np.array([f.step(float(v)) for v in x])
    gain = np.sqrt(2 * np.mean(y[n // 2:] ** 2))
    if order == 2:
        assert gain == pytest.approx(1 / math.sqrt(2), rel=1e-3)
    else:
        a = 2 * math.pi * fc * DT
        z = complex(math.cos(a), math.sin(a))
        assert gain == pytest.approx(abs((1 - math.exp(-a)) / (z - math.exp(-a))), rel=1e-3)


def test_lowpass_refuses_cutoff_at_or_above_nyquist():
    with pytest.raises(ConfigError, match=r"cutoff_Hz = 500\.0: expected a frequency below Nyquist"):
        LowPass(500.0, DT)
    with pytest.raises(ConfigError, match="order"):
        LowPass(10.0, DT, order=3)


def test_filtered_difference_is_lowpass_of_difference(setup, noisy_block):
    fd = make_estimator("encoder", setup).estimate(noisy_block)
    lp = LowPass(30.0, DT, 2)
    expected = np.array([lp.step(float(x)) for x in fd])
    params = EncoderFilteredParams(cutoff_Hz=30.0, order=2)
    got = make_estimator("encoder-filtered", setup, params).estimate(noisy_block)
    np.testing.assert_array_equal(got, expected)


@pytest.mark.parametrize(
    ("kwargs", "key"),
    [({"dt_s": 0.0}, "dt_s"), ({"counts_per_rev": 0}, "counts_per_rev"), ({"resistance_ohm": -1.0}, "resistance_ohm"),
     ({"torque_constant_NmA": 0.0}, "torque_constant_NmA"), ({"inductance_H": -1e-3}, "inductance_H"),
     ({"counts_per_rev": 4096.0}, "counts_per_rev")],
)
def test_bad_setup_names_the_field(kwargs, key):
    with pytest.raises(ConfigError, match=rf"^{key} = "):
        EstimatorSetup(**kwargs)
