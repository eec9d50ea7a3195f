"""Sensor models: an incremental encoder and an analog channel (Hall current sensor or
voltage divider) read by an ADC.

Encoder. ``counts = floor(theta_motor / delta)`` with ``delta = 2 pi / counts_per_rev``: the
count changes on each edge, as a quadrature decoder's does. Default 4096 counts/rev, as in the
paper (0.2 rev/s = 0.82 counts/ms). A capture timer stamps the last edge of each tick: the time
the angle, taken as linear across the tick, crossed the last count boundary, floored to the
timer's resolution (default 1 us). A reversal inside one tick is not resolved.

Analog channel. The true quantity ``x`` (A or V) passes, in this order, through
1. the sensor's bandwidth: a first-order low-pass, integrated exactly for an input that is
   linear within the tick (a step at the tick's start, then a ramp), ``bandwidth_Hz = inf``
   for none;
2. the transducer: ``v = zero_V + sensitivity_V_per_unit * (x + offset)`` plus white noise
   of ``noise_rms`` (in the measured unit) per ADC conversion;
3. the ADC: ``adc_bits`` over [``adc_low_V``, ``adc_high_V``], clipped at the rails
   (``adc_bits = 0``: an ideal converter);
4. oversampling: ``oversampling`` conversions spread evenly over the tick, ending at the
   sample instant, averaged. Averaging n conversions divides the noise by sqrt(n) (the
   conversions are further apart than the noise's correlation time) and delays the reading
   by ``(n - 1) T / (2 n)``.
The host converts back with the nominal sensitivity and zero.

Default current sensor: Allegro ACS712ELCTR-05B (data sheet, "x05B performance
characteristics"): 185 mV/A, output 2.5 V at zero current on a 5 V supply, noise 21 mV
peak-to-peak with C_F = 47 nF, i.e. a 2 kHz bandwidth; 21/6 = 3.5 mV rms, i.e. 19 mA rms.
Its offset is taken as calibrated out at power-up (set ``offset`` to study one: the data
sheet's zero-current output error is tens of mV). Read by a 12-bit ADC over 0-5 V: one LSB is
1.22 mV, 6.6 mA.

Default voltage sensor: a differential divider of 0.1 V/V around 2.5 V into the same ADC
(one LSB is 12.2 mV of motor voltage), filtered at 2 kHz, 5 mV rms of noise.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from estimation import checks
from estimation.errors import ConfigError

__all__ = ["AnalogChannel", "AnalogSensorParams", "Encoder", "EncoderParams"]

_NOISE_BLOCK = 4096
#: The most conversions per tick a channel simulates.
MAX_OVERSAMPLING = 1024
#: The largest voltage of an analog channel, V: its zero, its ADC's rails, its noise and offset at the output.
_MAX_V = 1e3
#: The narrowest ADC input range, V.
_MIN_SPAN_V = 1e-6
#: The lowest finite bandwidth, Hz (a time constant of 1.8 days).
_MIN_BANDWIDTH_HZ = 1e-3


@dataclass(frozen=True, kw_only=True)
class EncoderParams:
    """Incremental encoder on the motor shaft.

    Attributes
    ----------
    counts_per_rev : int
        Counts per motor revolution after quadrature decoding (integer >= 1).
    timer_resolution_s : float
        Resolution of the edge capture timer, s (1e-12 to 1).
    """

    counts_per_rev: int = 4096
    timer_resolution_s: float = 1e-6

    def __post_init__(self) -> None:
        checks.integer_between("counts_per_rev", self.counts_per_rev, 1, 2**53,
                               "counts a float64 holds exactly; the ideal encoder of the Z-width theory is 2^40")
        checks.between("timer_resolution_s", self.timer_resolution_s, 1e-12, 1.0,
                       "a capture timer's, s: a time over it stays a finite count")


class Encoder:
    """Turns the motor angle into counts and stamps edges (see the module docstring)."""

    def __init__(self, params: EncoderParams) -> None:
        self._per_rad = params.counts_per_rev / (2.0 * math.pi)
        self._resolution = params.timer_resolution_s

    def counts(self, motor_angle_rad: float) -> int:
        """``floor(theta / delta)``."""
        return math.floor(motor_angle_rad * self._per_rad)

    def edge_time(self, t0: float, dt: float, angle0: float, angle1: float, counts0: int, counts1: int) -> float:
        """Time of the last edge in a tick from ``(t0, angle0, counts0)`` to ``t0 + dt`` (``counts1``
        differs from ``counts0``): the crossing of the last boundary, floored to the timer."""
        # the last boundary crossed: counts1 going up, counts1 + 1 going down
        boundary = (counts1 if counts1 > counts0 else counts1 + 1) / self._per_rad
        t = t0 + dt * (boundary - angle0) / (angle1 - angle0)
        return math.floor(t / self._resolution) * self._resolution


@dataclass(frozen=True, kw_only=True)
class AnalogSensorParams:
    """An analog sensor and its ADC. Units of the measured quantity: A or V.

    Attributes
    ----------
    sensitivity_V_per_unit : float
        Transducer output per unit of the measured quantity (V/A or V/V), of magnitude 1e-9 to
        1e9 (negative for an inverted output).
    zero_V : float
        Transducer output at zero input, V (-1e3 to 1e3).
    noise_rms : float
        White noise per conversion, rms, in the measured unit (>= 0; at most 1e3 V at the
        transducer's output, ``noise_rms * |sensitivity_V_per_unit| <= 1e3``).
    offset : float
        Input-referred offset in the measured unit (at most 1e3 V at the output, as the noise).
    bandwidth_Hz : float
        First-order bandwidth, Hz (at least 1e-3; ``inf`` for an ideal sensor).
    adc_bits : int
        ADC resolution (integer from 0 to 32; 0 for an ideal converter).
    adc_low_V, adc_high_V : float
        ADC input range, V (each from -1e3 to 1e3, high at least 1e-6 above low).
    oversampling : int
        Conversions averaged per tick (integer >= 1).
    """

    sensitivity_V_per_unit: float = 0.185
    zero_V: float = 2.5
    noise_rms: float = 0.0035 / 0.185
    offset: float = 0.0
    bandwidth_Hz: float = 2000.0
    adc_bits: int = 12
    adc_low_V: float = 0.0
    adc_high_V: float = 5.0
    oversampling: int = 1

    def __post_init__(self) -> None:
        # ranges wide enough for any transducer and ADC, narrow enough that every voltage, LSB and
        # code derived from them stays a finite number
        gain = abs(checks.magnitude_between("sensitivity_V_per_unit", self.sensitivity_V_per_unit, 1e-9, 1e9,
                                            "a transducer's gain"))
        checks.between("zero_V", self.zero_V, -_MAX_V, _MAX_V, "an ADC's zero, in volts")
        checks.non_negative("noise_rms", self.noise_rms)
        checks.finite("offset", self.offset)
        for key, low in (("noise_rms", 0.0), ("offset", -_MAX_V / gain)):
            if abs(getattr(self, key)) * gain > _MAX_V:
                raise ConfigError(key, getattr(self, key), f"a value from {low:g} to {_MAX_V / gain:g} (at most "
                                                           f"{_MAX_V:g} V at the transducer's output, at "
                                                           f"sensitivity_V_per_unit = {self.sensitivity_V_per_unit:g})")
        if isinstance(self.bandwidth_Hz, bool) or not isinstance(self.bandwidth_Hz, int | float) \
                or not self.bandwidth_Hz >= _MIN_BANDWIDTH_HZ:
            raise ConfigError("bandwidth_Hz", self.bandwidth_Hz, f"a number >= {_MIN_BANDWIDTH_HZ:g} (inf for an ideal "
                                                                 "sensor; a lower one's time constant is days)")
        checks.integer_between("adc_bits", self.adc_bits, 0, 32, "bits of an ADC")
        checks.between("adc_low_V", self.adc_low_V, -_MAX_V, _MAX_V, "an ADC's input, in volts")
        checks.between("adc_high_V", self.adc_high_V, -_MAX_V, _MAX_V, "an ADC's input, in volts")
        if not self.adc_high_V - self.adc_low_V >= _MIN_SPAN_V:
            raise ConfigError("adc_high_V", self.adc_high_V, f"a voltage at least {_MIN_SPAN_V:g} V above adc_low_V "
                                                             f"({self.adc_low_V})")
        checks.integer_between("oversampling", self.oversampling, 1, MAX_OVERSAMPLING,
                               "conversions per tick, each simulated: an ADC makes tens per tick")

    @classmethod
    def ideal(cls) -> AnalogSensorParams:
        """No bandwidth limit, noise, offset or quantisation."""
        return cls(noise_rms=0.0, bandwidth_Hz=math.inf, adc_bits=0)

    @classmethod
    def voltage_divider(cls) -> AnalogSensorParams:
        """The default motor-voltage sensor (see the module docstring)."""
        return cls(sensitivity_V_per_unit=0.1, noise_rms=0.005)

    @property
    def lsb(self) -> float:
        """One ADC step in the measured unit (0 for an ideal converter)."""
        if self.adc_bits == 0:
            return 0.0
        return (self.adc_high_V - self.adc_low_V) / 2**self.adc_bits / abs(self.sensitivity_V_per_unit)


class AnalogChannel:
    """One analog sensor and its ADC (see the module docstring).

    Parameters
    ----------
    params : AnalogSensorParams
        The sensor.
    dt_s : float
        Tick period, s.
    rng : Generator
        Source of the noise; draws are made in blocks of 4096, never per tick.
    """

    def __init__(self, params: AnalogSensorParams, dt_s: float, rng: np.random.Generator) -> None:
        self._rng = rng
        self._n = params.oversampling
        tau = 0.0 if math.isinf(params.bandwidth_Hz) else 1.0 / (2.0 * math.pi * params.bandwidth_Hz)
        self._tau = tau
        self._dt = dt_s
        # conversion j of n happens at t_k + (j + 1) T / n: its elapsed time and filter decay
        self._elapsed = [(j + 1) * dt_s / self._n for j in range(self._n)]
        self._decay = [math.exp(-e / tau) if tau > 0.0 else 0.0 for e in self._elapsed]
        self._gain = params.sensitivity_V_per_unit
        self._zero = params.zero_V
        # v = zero + gain (y + offset) = output_at_zero + gain y
        self._output_at_zero = params.zero_V + params.sensitivity_V_per_unit * params.offset
        self._sigma_V = params.noise_rms * abs(params.sensitivity_V_per_unit)
        self._bits = params.adc_bits
        self._codes_max = 2**params.adc_bits - 1
        self._lsb_V = (params.adc_high_V - params.adc_low_V) / 2**params.adc_bits if params.adc_bits else 0.0
        self._inv_lsb = 1.0 / self._lsb_V if params.adc_bits else 0.0
        self._low = params.adc_low_V
        # noise in volts, drawn in blocks (all zeros for a noiseless sensor)
        self._noise: list[float] = []
        self._noise_at = 0
        self._refill()
        self.reset(0.0)

    def reset(self, x: float) -> None:
        """Settle the sensor on the input ``x``."""
        self._y = x
        self.saturated = False

    def _refill(self) -> None:
        if self._sigma_V > 0.0:
            self._noise = (self._sigma_V * self._rng.standard_normal(_NOISE_BLOCK)).tolist()
        elif not self._noise:
            self._noise = [0.0] * _NOISE_BLOCK
        self._noise_at = 0

    def measure(self, x_start: float, x_end: float) -> float:
        """Read the channel at the end of a tick over which the input went linearly from
        ``x_start`` (just after the tick began) to ``x_end``.

        Returns the host's value in the measured unit; :attr:`saturated` tells whether a
        conversion hit an ADC rail.
        """
        y0 = self._y
        slope = (x_end - x_start) / self._dt
        s_tau = slope * self._tau
        a = y0 - x_start + s_tau
        start = x_start - s_tau
        v0, gain = self._output_at_zero, self._gain
        bits, low, lsb, inv_lsb, top = self._bits, self._low, self._lsb_V, self._inv_lsb, self._codes_max
        noise = self._noise
        total = 0.0
        saturated = False
        y = y0
        for j in range(self._n):
            if self._noise_at == _NOISE_BLOCK:
                self._refill()
                noise = self._noise
            # y' = (x - y)/tau with x = x_start + slope t:
            # y(t) = x(t) - slope tau + (y(0) - x_start + slope tau) exp(-t/tau)
            y = start + slope * self._elapsed[j] + a * self._decay[j]
            v = v0 + gain * y + noise[self._noise_at]
            self._noise_at += 1
            if bits:
                # nearest code, clipped at the rails
                code = math.floor((v - low) * inv_lsb + 0.5)
                if code <= 0 or code >= top:
                    saturated = True
                    code = 0 if code < 0 else (code if code < top else top)
                v = low + code * lsb
            total += v
        self._y = y
        self.saturated = saturated
        return (total / self._n - self._zero) / self._gain
