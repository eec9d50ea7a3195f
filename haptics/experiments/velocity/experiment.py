"""The paper's experiment: each estimator against the true speed of the simulated motor.

Set-up, as on the paper's bench: the motor driven in voltage mode through the PWM bridge,
read by the encoder and the Hall sensor at 1 kHz.

* Held speeds. A dynamometer holds the shaft at each speed: a strong viscous coupling to a
  speed source (a hand of no inertia and no spring, so nothing is held per tick, whose damping
  is :data:`DYNAMOMETER_FACTOR` = 100 times the motor's own back-EMF damping K^2/R, reflected to
  the handle by the ratio squared: :func:`dynamometer`). The bridge is commanded the voltage
  that would hold that speed alone (against the motor's and the handle's friction, plus the
  dead-time error), so the current is what the free motor would draw there, and the
  dynamometer only takes up the bridge's duty quantisation (12 bits at 24 V: 11.7 mV, 0.5
  rad/s of an RE 25's back-EMF, which open-loop voltage holds could not resolve). A voltage
  error e leaves the motor at ``e / (K (1 + 100 + b R / K^2))`` from the held speed, so every
  held speed is met within ``V_s / 2^bits / (101 K)`` (:func:`hold_tolerance_rad_s`, the half
  duty step: 2.5 mrad/s on the RE 25, 24 mrad/s on a Hapkit's 8-bit PWM). After ``settle_s`` the next
  ``hold_s`` are scored. Per estimator and speed: the bias (mean error, % of the speed), its
  standard error (from the means of 10 consecutive batches, which holds for the filtered,
  correlated errors too), and the noise (standard deviation of the error, rad/s).
* Lowest resolved speed: the lowest held speed from which every faster one has
  ``|bias| <= bias_limit_pct`` and ``noise <= noise_limit_pct`` of the speed (defaults 5 %,
  the top of the paper's 2-5 % band, and 10 %, a signal-to-noise of 10). A bias whose
  standard error is larger than the limit cannot be told from zero: hold longer.
* Load-driven motion: the bridge holds the voltage of 1 rev/s while the dynamometer's speed source
  swings ``load_amplitude_rad_s`` about it at each of ``load_frequencies_Hz``: the speed changes
  by a torque no motor model knows (as a hand's), so a model-based estimator's delay shows here
  and not on the voltage-driven sinusoids below. Per estimator the rms error and the delay.
* Fast sinusoidal commands (the paper's Fig. 9), the motor free (no dynamometer):
  ``V = A sin(2 pi f t)``; per estimator the
  rms error and the delay (lag of the peak of the cross-correlation with the true speed,
  refined by a parabola through the three best lags).

Each estimator runs offline on the recorded samples (``Estimator.estimate``), which equals
running it in the loop.
"""

from __future__ import annotations

import dataclasses
import math
import textwrap
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy.signal import correlate, correlation_lags

from estimation import CurrentModelParams, SampleBlock, checks, estimator_names
from estimation.errors import ConfigError
from haptics.device.beliefs import EstimatorVariant, describe_beliefs
from haptics.device.config import DeviceConfig
from haptics.device.driver import DriverParams, PwmBridge
from haptics.device.hand import HandParams, Sinusoid, SpeedHold
from haptics.device.simulated import SimulatedDevice
from haptics.loop.guard import MAX_TICKS

#: The dynamometer's damping in units of the motor's back-EMF damping K^2/R (module docstring).
DYNAMOMETER_FACTOR = 100.0
#: The slowest and the fastest held speed, rev/s (3.6 degrees a second; 60 000 rpm, past the
#: no-load speed of small motors).
SPEED_RANGE_REV_S = (1e-3, 1e3)
#: The fewest ticks scored at a held speed (the bias's standard error is from 10 batches of them).
MIN_HOLD_TICKS = 10

__all__ = ["DYNAMOMETER_FACTOR", "Variant", "VelocityExperiment", "VelocityResult", "default_variants",
           "describe_variant", "dynamometer", "hold_tolerance_rad_s", "run_velocity_experiment"]

REV = 2.0 * math.pi

#: An estimator as the experiment runs it: a label, a registered name, its parameters and the
#: beliefs it changes (:class:`~haptics.device.beliefs.EstimatorVariant`).
Variant = EstimatorVariant


def dynamometer(config: DeviceConfig) -> HandParams:
    """The held-speed coupling of ``config``'s device: no inertia, no spring, a damping of
    :data:`DYNAMOMETER_FACTOR` times the motor's K^2/R reflected to the handle (times the ratio
    squared)."""
    m = config.motor
    back_emf = m.torque_constant_NmA ** 2 / m.resistance_ohm * config.mechanism.transmission_ratio ** 2
    return HandParams(inertia_kgm2=0.0, stiffness_Nm_rad=0.0, damping_Nms_rad=DYNAMOMETER_FACTOR * back_emf)


def hold_tolerance_rad_s(config: DeviceConfig) -> float:
    """The farthest a held motor speed can be from its target: the bridge's half duty step
    ``V_s / 2^bits`` over ``K (1 + DYNAMOMETER_FACTOR)``, rad/s (module docstring)."""
    half_step = config.driver.supply_V / 2 ** config.driver.duty_bits
    return half_step / (abs(config.motor.torque_constant_NmA) * (1.0 + DYNAMOMETER_FACTOR))


def _hold_voltage(dyno: DeviceConfig, motor_speed_rad_s: float, settle: int) -> float:
    """The bridge's command that holds ``motor_speed_rad_s`` alone on the dynamometer ``dyno``:
    the steady voltage against the motor's friction and the handle's reflected to the motor, plus
    the dead-time error, then trimmed by the speed error it leaves after ``settle`` ticks, until
    that is within :func:`hold_tolerance_rad_s` (at most three times: the plant's friction is not
    exactly its nominal Coulomb law at low speeds)."""
    m, mech, hand = dyno.motor, dyno.mechanism, dyno.hand
    assert hand is not None
    ratio = mech.transmission_ratio
    shaft = dataclasses.replace(
        m, viscous_friction_Nms=m.viscous_friction_Nms + mech.handle_viscous_friction_Nms / ratio**2,
        coulomb_friction_Nm=m.coulomb_friction_Nm + mech.handle_coulomb_friction_Nm / ratio)
    v = shaft.steady_voltage(motor_speed_rad_s) + dyno.driver.dead_time_error_V
    if settle < 2:
        return v
    k, r = m.torque_constant_NmA, m.resistance_ohm
    bridge, tolerance = PwmBridge(dyno.driver), hold_tolerance_rad_s(dyno)
    for _ in range(_TRIMS):
        trial = SimulatedDevice(dyno, rng=np.random.default_rng(0), intent=SpeedHold(motor_speed_rad_s / ratio))
        _, truth = _record(trial, np.full(settle, v))
        error = float(truth[settle // 2:].mean()) - motor_speed_rad_s
        if abs(error) <= tolerance:
            break
        # K e / R = dw (K^2/R + b + B_d): the voltage e that leaves the speed dw off, from the
        # command as the bridge quantised it (its duty step; the dead time as for a positive current)
        applied = bridge.applied_voltage(v, 1.0) + dyno.driver.dead_time_error_V
        v = applied - error * (k + r * (shaft.viscous_friction_Nms + hand.damping_Nms_rad / ratio**2) / k)
    return v


#: The most trims of a hold voltage (the plant's friction at low speed is not quite linear in it).
_TRIMS = 3


def default_variants() -> tuple[Variant, ...]:
    """Every registered estimator with the configuration's parameters; method 1 without its
    low-pass; method 1 believing R 10 % high (copper 25 K warmer than when it was measured); and the fused
    estimator believing R 20 % low and 20 % high (beside what the configuration has them believe)."""
    return (*(Variant(name, name) for name in estimator_names()),
            Variant("current-raw", "current", CurrentModelParams(cutoff_Hz=math.inf)),
            Variant("current-R+10%", "current", model={"resistance_ohm": "1.1x"}),
            Variant("fused-R-20%", "fused", model={"resistance_ohm": "0.8x"}),
            Variant("fused-R+20%", "fused", model={"resistance_ohm": "1.2x"}))


def _low_pass(p: Any) -> str:
    return "no low-pass" if p.cutoff_Hz == math.inf else f"low-pass {p.cutoff_Hz:g} Hz, order {p.order}"


#: What each built-in estimator computes, in words (the encoder's counts, the measured current i and
#: voltage V; the paper's methods), from the parameters it runs with.
_DESCRIPTIONS: dict[str, Callable[[Any], str]] = {
    "current": lambda p: f"method 1, (V - R i - L di/dt) / K; {_low_pass(p)}",
    "current-integral": lambda p: f"method 2, integrated motor equation, differenced; {_low_pass(p)}",
    "encoder": lambda p: "counts, difference over one tick",
    "encoder-filtered": lambda p: f"counts, difference over one tick; {_low_pass(p)}",
    "encoder-window": lambda p: f"counts, difference over a {1e3 * p.window_s:g} ms window (CHAI3D's)",
    "foaw": lambda p: f"counts, first-order adaptive window up to {p.window_max} ticks, {p.fit} fit, bound "
                      f"{p.noise_bound_counts:g} counts",
    "levant": lambda p: f"counts, Levant's sliding-mode differentiator, |acceleration| <= {p.accel_bound_rad_s2:g} "
                        "rad/s^2",
    "kalman-cv": lambda p: f"counts, Kalman filter, constant speed, q = {p.process_noise_rad2_s3:g} rad^2/s^3",
    "kalman-ca": lambda p: f"counts, Kalman filter, constant acceleration, q = {p.process_noise_rad2_s5:g} rad^2/s^5",
    "least-squares": lambda p: f"counts, slope of the least-squares {'line' if p.degree == 1 else 'parabola'} "
                               f"through the last {p.window}",
    "time-stamp": lambda p: f"times of the encoder's edges, slope of the line through the last {p.events}",
    "fused": lambda p: "motor-model Kalman filter of counts, i, V; R "
                       + (f"adapted over {p.adapt_time_s:g} s" if p.adapt_resistance else "fixed"),
}


def describe_variant(variant: Variant, config: DeviceConfig) -> str:
    """What ``variant`` runs on ``config``, in a few words: its estimator with the parameters it runs
    with, and how far the motor model it believes is from the plant's, if it is."""
    params = variant.parameters(config)
    describe = _DESCRIPTIONS.get(variant.name)
    if describe is not None:
        text = describe(params)
    else:  # a plug-in's estimator: its registered name and its parameters
        text = f"estimator {variant.name!r}"
        if params is not None:
            text += " (" + ", ".join(f"{k} {v}" for k, v in (_params_json(params) or {}).items()) + ")"
    off = describe_beliefs(config.estimator_setup(variant.beliefs(config)), config.plant_setup())
    if off:
        text += f"; its {off}"
    return text


@dataclass(frozen=True, kw_only=True)
class VelocityExperiment:
    """What the experiment runs.

    Attributes
    ----------
    speeds_rev_s : tuple of float
        Held motor speeds, rev/s (each within :data:`SPEED_RANGE_REV_S`).
    settle_s, hold_s : float
        Time to settle at each speed, then time scored, s (at least :data:`MIN_HOLD_TICKS` ticks).
        Every run is kept for the figures: all of them together are at most
        :data:`~haptics.loop.guard.MAX_TICKS` ticks (:func:`run_velocity_experiment` checks it).
    load_frequencies_Hz : tuple of float
        Frequencies of the dynamometer's speed swings about 1 rev/s (scored like the sinusoids), Hz.
    load_amplitude_rad_s : float
        Amplitude of those swings, rad/s.
    sine_frequencies_Hz : tuple of float
        Frequencies of the sinusoidal voltage commands, Hz.
    sine_amplitude_V, sine_duration_s : float
        Amplitude, V, and length, s, of each sinusoidal command; the first 0.2 s of each are not
        scored.
    bias_limit_pct, noise_limit_pct : float
        Criterion of a resolved speed, percent of the speed.
    seed : int
        Seed of the sensors' noise.
    variants : tuple of Variant, optional
        The estimators as the experiment runs them (default: the configuration's
        ``[estimators.variants]``, or :func:`default_variants` if it has none).
    """

    speeds_rev_s: tuple[float, ...] = (0.05, 0.1, 0.15, 0.2, 0.25, 0.3, 0.5, 0.75, 1.0, 1.5, 2.0, 3.0, 5.0)
    settle_s: float = 0.5
    hold_s: float = 5.0
    load_frequencies_Hz: tuple[float, ...] = (5.0, 20.0)
    load_amplitude_rad_s: float = 5.0
    sine_frequencies_Hz: tuple[float, ...] = (5.0, 20.0)
    sine_amplitude_V: float = 2.0
    sine_duration_s: float = 1.2
    bias_limit_pct: float = 5.0
    noise_limit_pct: float = 10.0
    seed: int = 0
    variants: tuple[Variant, ...] | None = None

    def __post_init__(self) -> None:
        if not self.speeds_rev_s:
            raise ConfigError("speeds_rev_s", self.speeds_rev_s, "at least one speed")
        for s in self.speeds_rev_s:
            checks.between("speeds_rev_s", s, *SPEED_RANGE_REV_S, "a motor's speed, rev/s")
        checks.non_negative("settle_s", self.settle_s)
        checks.positive("hold_s", self.hold_s)
        for f in self.sine_frequencies_Hz:
            checks.positive("sine_frequencies_Hz", f)
        for f in self.load_frequencies_Hz:
            checks.positive("load_frequencies_Hz", f)
        checks.positive("load_amplitude_rad_s", self.load_amplitude_rad_s)
        checks.positive("sine_amplitude_V", self.sine_amplitude_V)
        if self.sine_duration_s <= 0.2:
            raise ConfigError("sine_duration_s", self.sine_duration_s, "more than the 0.2 s not scored")
        checks.positive("bias_limit_pct", self.bias_limit_pct)
        checks.positive("noise_limit_pct", self.noise_limit_pct)


@dataclass(frozen=True)
class Run:
    """One recorded run: the samples, the true motor speed, and the estimates by label."""

    samples: SampleBlock
    true_speed: NDArray[np.float64]
    estimates: dict[str, NDArray[np.float64]]
    scored: slice


@dataclass
class VelocityResult:
    """Everything the experiment measured; :meth:`to_json` is the ``--json`` object."""

    experiment: VelocityExperiment
    config: DeviceConfig
    held: list[dict[str, Any]]
    lowest_resolved_rev_s: dict[str, float | None]
    load: list[dict[str, Any]]
    sine: list[dict[str, Any]]
    runs: dict[str, Run]
    elapsed_s: float = 0.0
    figures: list[str] = field(default_factory=list)

    @property
    def variants(self) -> tuple[Variant, ...]:
        """The estimators it ran."""
        assert self.experiment.variants is not None  # set by run_velocity_experiment
        return self.experiment.variants

    def labels(self) -> list[str]:
        return [v.label for v in self.variants]

    def to_json(self) -> dict[str, Any]:
        e = self.experiment
        return {
            "setup": {
                "tick_s": self.config.simulation.tick_s,
                "counts_per_rev": self.config.encoder.counts_per_rev,
                "current_noise_rms_A": self.config.current_sensor.noise_rms,
                "current_lsb_A": self.config.current_sensor.lsb,
                "voltage_lsb_V": self.config.voltage_sensor.lsb,
                "dynamometer_Nms_rad": dynamometer(self.config).damping_Nms_rad,
                "hold_tolerance_rad_s": hold_tolerance_rad_s(self.config),
                "plant": dataclasses.asdict(self.config.plant_setup()),
                "seed": e.seed,
            },
            "estimators": {v.label: self._variant_json(v) for v in self.variants},
            "criterion": {"bias_limit_pct": e.bias_limit_pct, "noise_limit_pct": e.noise_limit_pct},
            "held": self.held,
            "lowest_resolved_rev_s": self.lowest_resolved_rev_s,
            "load": self.load,
            "sine": self.sine,
            "figures": self.figures,
            "elapsed_s": round(self.elapsed_s, 3),
        }

    def _variant_json(self, v: Variant) -> dict[str, Any]:
        believed = self.config.estimator_setup(v.beliefs(self.config))
        plant = self.config.plant_setup()
        return {"name": v.name, "params": _params_json(v.parameters(self.config)),
                "believed": {k: getattr(believed, k) for k in _BELIEVED},
                "resistance_factor": round(believed.resistance_ohm / plant.resistance_ohm, 12)}

    def table(self) -> str:
        """The results as text, at most :data:`TABLE_WIDTH` characters a line: what each label runs
        (:func:`describe_variant`); per estimator and held speed, the bias (% of the speed) and the
        noise (rad/s); then its lowest resolved speed and its error and delay on each load swing and
        each sinusoid. ``results.json`` (``--json``) has every number, with the biases' standard errors."""
        labels = self.labels()
        e = self.experiment
        width = max(len(x) for x in labels)
        lines = ["estimators (counts: the encoder's; i, V: measured current, voltage; methods 1, 2: the paper's)"]
        plant = self.config.plant_setup()
        for v in self.variants:
            lines += _wrap(describe_variant(v, self.config), first=f"  {v.label:<{width}}  ")
        if any(self.config.estimator_setup(v.beliefs(self.config)) != plant for v in self.variants):
            lines += _wrap(f"(its R x % high or low: it believes the motor's resistance, {plant.resistance_ohm:g} ohm, "
                           "x % off, and so for L, K and the inertia J; where R is adapted, at the start)")
        speed = [f"{r['target_rev_s']:g}" for r in self.held]

        def held(key: str, fmt: str) -> list[tuple[str, list[tuple[str, list[str]]]]]:
            return [("", [(s, [format(r["estimators"][x][key], fmt) for x in labels])])
                    for s, r in zip(speed, self.held, strict=True)]

        lines += ["", "held speeds, bias: mean error of the estimate, % of the speed (+: it reads fast)"]
        lines += _text_table("rev/s", labels, held("bias_pct", "+.1f"))
        lines += ["", "held speeds, noise: standard deviation of the error, rad/s"]
        lines += _text_table("rev/s", labels, held("noise_rad_s", ".3f"))
        dynamic = [("lowest", [("rev/s", [_fmt_speed(self.lowest_resolved_rev_s[x]) for x in labels])])]
        for kind, rows in (("load", self.load), ("sine", self.sine)):
            for r in rows:
                scores = [r["estimators"][x] for x in labels]
                dynamic.append((f"{kind} {r['frequency_Hz']:g} Hz",
                                [("rad/s", [f"{c['rms_error_rad_s']:.2f}" for c in scores]),
                                 ("ms", [f"{c['delay_ms']:.2f}" for c in scores])]))
        lines += ["", "lowest resolved speed; load swings and sinusoids: rms error and delay of the estimate"]
        lines += _text_table("", labels, dynamic)
        lines.append("")
        notes = [f"lowest: the lowest held speed at which it and every faster one have |bias| <= "
                 f"{e.bias_limit_pct:g} % and noise <= {e.noise_limit_pct:g} % of the speed (none: not even the "
                 "fastest)."]
        if self.load:
            notes.append(f"load: the bridge at the voltage of 1 rev/s, the dynamometer swinging the speed by "
                         f"{e.load_amplitude_rad_s:g} rad/s about it (a torque no motor model knows).")
        if self.sine:
            notes.append(f"sine: the free motor driven by a {e.sine_amplitude_V:g} V sinusoidal voltage.")
        notes.append("Delay: lag behind the true speed (+: late). Every number, the true speeds and the biases' "
                     "standard errors are in results.json.")
        for note in notes:
            lines += _wrap(note)
        return "\n".join(lines)


#: The believed constants the JSON gives per estimator.
_BELIEVED = ("resistance_ohm", "inductance_H", "torque_constant_NmA", "inertia_kgm2")

#: The longest line of :meth:`VelocityResult.table`, characters.
TABLE_WIDTH = 100


def _wrap(text: str, first: str = "") -> list[str]:
    """``text`` in lines of at most :data:`TABLE_WIDTH`, the first led by ``first``, the others indented as deep."""
    return textwrap.wrap(text, TABLE_WIDTH, initial_indent=first, subsequent_indent=" " * len(first),
                         break_on_hyphens=False) or [first.rstrip()]


def _text_table(head: str, labels: list[str], groups: list[tuple[str, list[tuple[str, list[str]]]]]) -> list[str]:
    """One row per label, then ``groups`` of columns, each ``(title, [(column title, cells)])``: the group's
    title centred over its columns, the columns' titles over their cells, right-aligned; ``head`` over the
    labels. The first layout that fits :data:`TABLE_WIDTH` of: every column as wide as the widest, two
    spaces between them, then one; each column as wide as its own widest, one space between. Wider
    still, it is cut into blocks of whole groups that fit, one under the other, each with the labels. A
    group's first column is widened if its title needs it."""
    name_w = max(len(head), *(len(x) for x in labels)) + 2
    own = [[max(len(title), *(len(c) for c in cells)) for title, cells in columns] for _, columns in groups]
    widest = max(w for g in own for w in g)

    def layout(gap: int, uniform: bool) -> list[tuple[str, list[tuple[str, list[str]]], list[int], int]]:
        out = []
        for (title, columns), own_widths in zip(groups, own, strict=True):
            widths = [widest] * len(columns) if uniform else list(own_widths)
            inner = sum(widths) + gap * (len(widths) - 1)
            if len(title) > inner:
                widths[0] += len(title) - inner
                inner = len(title)
            out.append((title, columns, widths, inner))
        return out

    def span(block: list[tuple[str, list[tuple[str, list[str]]], list[int], int]], gap: int) -> int:
        return name_w + sum(g[3] for g in block) + gap * (len(block) - 1)

    gap = 2
    for gap, uniform in ((2, True), (1, True), (1, False)):
        laid = layout(gap, uniform)
        if span(laid, gap) <= TABLE_WIDTH:
            break
    else:
        gap, laid = 2, layout(2, True)
    blocks: list[list[tuple[str, list[tuple[str, list[str]]], list[int], int]]] = [[]]
    for g in laid:
        if blocks[-1] and span([*blocks[-1], g], gap) > TABLE_WIDTH:
            blocks.append([])
        blocks[-1].append(g)
    sep = " " * gap
    lines: list[str] = []
    for block in blocks:
        if any(title for title, *_ in block):
            lines.append((" " * name_w + sep.join(title.center(inner) for title, _, _, inner in block)).rstrip())
        lines.append(head.rjust(name_w - 2) + "  " + sep.join(
            sep.join(t.rjust(w) for (t, _), w in zip(columns, widths, strict=True)) for _, columns, widths, _ in block))
        for i, label in enumerate(labels):
            lines.append(label.ljust(name_w) + sep.join(
                sep.join(cells[i].rjust(w) for (_, cells), w in zip(columns, widths, strict=True))
                for _, columns, widths, _ in block))
    return lines


def _fmt_speed(value: float | None) -> str:
    return "none" if value is None else f"{value:g}"


def _params_json(params: Any) -> dict[str, Any] | None:
    """An estimator's parameters for JSON (``inf`` as the string TOML spells it); ``None`` if it has none."""
    if params is None:
        return None
    return {k: str(v) if isinstance(v, float) and math.isinf(v) else v for k, v in dataclasses.asdict(params).items()}


def _record(device: SimulatedDevice, commands: NDArray[np.float64]) -> tuple[SampleBlock, NDArray[np.float64]]:
    n = commands.shape[0]
    block = SampleBlock.empty(n)
    truth = np.empty(n)
    sample = device.samples[0]
    command = [0.0]
    for k, u in enumerate(commands.tolist()):
        block.store(k, sample)
        truth[k] = device.true_motor_speed[0]
        command[0] = u
        device.write(command)
    return block, truth


def _estimate(variants: tuple[Variant, ...], config: DeviceConfig, block: SampleBlock) -> dict[str, NDArray]:
    return {v.label: v.build(config).estimate(block) for v in variants}


def delay_s(estimate: NDArray[np.float64], truth: NDArray[np.float64], dt_s: float, max_lag: int = 40) -> float:
    """Lag of ``estimate`` behind ``truth`` from the peak of their cross-correlation.

    The correlation of the two signals less their means is taken at lags ``-max_lag .. max_lag``
    ticks; its peak is refined by the parabola through it and its two neighbours (not at either
    end of the lags).

    Parameters
    ----------
    estimate, truth : ndarray
        Equally long series, sampled every ``dt_s``.
    dt_s : float
        Sample period, s.
    max_lag : int
        Largest lag searched, ticks.

    Returns
    -------
    float
        The delay in seconds, positive when ``estimate`` lags ``truth``.
    """
    e = estimate - estimate.mean()
    t = truth - truth.mean()
    # corr[lag] = sum_k e[k] t[k - lag], |lag| <= max_lag
    lags = correlation_lags(e.shape[0], t.shape[0])
    searched = np.abs(lags) <= max_lag
    lags = lags[searched]
    corr = correlate(e, t)[searched]
    k = int(np.argmax(corr))
    frac = 0.0
    if 0 < k < corr.shape[0] - 1:
        c0, c1, c2 = corr[k - 1], corr[k], corr[k + 1]
        # vertex of the parabola through (-1, c0), (0, c1), (1, c2)
        denominator = c0 - 2.0 * c1 + c2
        frac = 0.5 * (c0 - c2) / denominator if denominator != 0.0 else 0.0
    return float(lags[k] + frac) * dt_s


def _check_size(experiment: VelocityExperiment, dt: float) -> None:
    """Refuse, before anything is allocated, a hold shorter than :data:`MIN_HOLD_TICKS` ticks or runs
    longer than :data:`~haptics.loop.guard.MAX_TICKS` ticks in all (every run is kept for the figures:
    its samples, its true speed and each variant's estimate)."""
    e = experiment
    assert e.variants is not None
    if e.hold_s / dt < MIN_HOLD_TICKS:
        raise ConfigError("hold_s", e.hold_s, f"at least {MIN_HOLD_TICKS} ticks, {MIN_HOLD_TICKS * dt:g} s at a {dt:g} "
                                              "s tick (the bias's standard error is from 10 batches of them)")
    # ticks as floats, compared before anything is rounded: a hold of 1e308 s is inf ticks
    if (e.settle_s + e.hold_s) / dt > MAX_TICKS:
        raise ConfigError("hold_s", e.hold_s, f"at most {MAX_TICKS * dt - e.settle_s:g} s at a {dt:g} s tick (a held "
                                              f"speed's run is kept for the figures, at most {MAX_TICKS} ticks)")
    ticks = (len(e.speeds_rev_s) * (e.settle_s + e.hold_s)
             + (len(e.load_frequencies_Hz) + len(e.sine_frequencies_Hz)) * e.sine_duration_s) / dt
    if ticks > MAX_TICKS:
        per_tick = 8 * (len(dataclasses.fields(SampleBlock)) + 1 + len(e.variants))
        raise ConfigError("speeds_rev_s", e.speeds_rev_s,
                          f"{len(e.speeds_rev_s)} speeds' runs of at most {MAX_TICKS} ticks in all at a {dt:g} s tick, "
                          f"kept for the figures (held {e.settle_s + e.hold_s:g} s each: {ticks:.3g} ticks, about "
                          f"{ticks * per_tick / 1e9:.3g} GB at {per_tick} bytes a tick)")


def run_velocity_experiment(config: DeviceConfig, experiment: VelocityExperiment | None = None) -> VelocityResult:
    """Run the experiment on a bench version of ``config``: its hand replaced by the
    dynamometer (held speeds) or by nothing (sinusoids), its driver in voltage mode.

    Raises
    ------
    ConfigError
        For a hold too short, or runs too long to be kept (:func:`_check_size`).
    """
    experiment = experiment or VelocityExperiment()
    if experiment.variants is None:
        experiment = dataclasses.replace(experiment, variants=config.variants or default_variants())
    _check_size(experiment, config.simulation.tick_s)
    started = time.perf_counter()
    bench = dataclasses.replace(
        config, hand=None,
        driver=DriverParams(**{**dataclasses.asdict(config.driver), "mode": "voltage"}))
    dyno = dataclasses.replace(bench, hand=dynamometer(bench))
    ratio = bench.mechanism.transmission_ratio
    variants = experiment.variants
    dt = bench.simulation.tick_s
    rng = np.random.default_rng(experiment.seed)
    settle = round(experiment.settle_s / dt)
    hold = round(experiment.hold_s / dt)
    labels = [v.label for v in variants]
    held: list[dict[str, Any]] = []
    runs: dict[str, Run] = {}
    for target in experiment.speeds_rev_s:
        w = target * REV
        v = _hold_voltage(dyno, w, settle)
        device = SimulatedDevice(dyno, rng=rng, intent=SpeedHold(w / ratio))
        block, truth = _record(device, np.full(settle + hold, v))
        estimates = _estimate(variants, bench, block)
        scored = slice(settle, settle + hold)
        true_mean = float(truth[scored].mean())
        row: dict[str, Any] = {"target_rev_s": target, "command_V": round(v, 6),
                               "mean_rad_s": round(true_mean, 6), "held_error_rad_s": round(true_mean - w, 7),
                               "estimators": {}}
        for label in labels:
            err = estimates[label][scored] - truth[scored]
            batches = err[: err.shape[0] // 10 * 10].reshape(10, -1).mean(axis=1)
            row["estimators"][label] = {
                "bias_pct": round(100.0 * float(err.mean()) / true_mean, 4),
                "bias_se_pct": round(100.0 * float(batches.std(ddof=1)) / math.sqrt(10) / true_mean, 4),
                "noise_rad_s": round(float(err.std()), 5),
            }
        held.append(row)
        runs[f"held {target:g} rev/s"] = Run(block, truth, estimates, scored)
    lowest = {label: _lowest_resolved(held, label, experiment) for label in labels}
    load: list[dict[str, Any]] = []
    w_load = REV
    v_load = _hold_voltage(dyno, w_load, settle)
    for f in experiment.load_frequencies_Hz:
        n = round(experiment.sine_duration_s / dt)
        # the motor's speed swings by the amplitude: the handle's by it over the ratio
        swing = Sinusoid(experiment.load_amplitude_rad_s / (2.0 * math.pi * f * ratio), f)
        device = SimulatedDevice(dyno, rng=rng, intent=SpeedHold(w_load / ratio) + swing)
        block, truth = _record(device, np.full(n, v_load))
        estimates = _estimate(variants, bench, block)
        scored = slice(round(0.2 / dt), n)
        load.append({"frequency_Hz": f, "amplitude_rad_s": experiment.load_amplitude_rad_s,
                     "estimators": _dynamic_scores(labels, estimates, truth, scored, dt)})
        runs[f"load {f:g} Hz"] = Run(block, truth, estimates, scored)
    sine: list[dict[str, Any]] = []
    device = SimulatedDevice(bench, rng=rng)
    for f in experiment.sine_frequencies_Hz:
        n = round(experiment.sine_duration_s / dt)
        t = np.arange(n) * dt
        device.reset()
        block, truth = _record(device, experiment.sine_amplitude_V * np.sin(2.0 * math.pi * f * t))
        estimates = _estimate(variants, bench, block)
        scored = slice(round(0.2 / dt), n)
        sine.append({"frequency_Hz": f, "amplitude_V": experiment.sine_amplitude_V,
                     "true_peak_rad_s": round(float(np.abs(truth[scored]).max()), 4),
                     "estimators": _dynamic_scores(labels, estimates, truth, scored, dt)})
        runs[f"sine {f:g} Hz"] = Run(block, truth, estimates, scored)
    return VelocityResult(experiment, bench, held, lowest, load, sine, runs, time.perf_counter() - started)


def _dynamic_scores(labels: list[str], estimates: dict[str, NDArray], truth: NDArray[np.float64], scored: slice,
                    dt: float) -> dict[str, dict[str, float]]:
    """Per estimator, the rms error and the delay over the scored ticks."""
    scores = {}
    for label in labels:
        err = estimates[label][scored] - truth[scored]
        scores[label] = {
            "rms_error_rad_s": round(float(np.sqrt(np.mean(err * err))), 5),
            "delay_ms": round(1e3 * delay_s(estimates[label][scored], truth[scored], dt), 3),
        }
    return scores


def _lowest_resolved(held: list[dict[str, Any]], label: str, experiment: VelocityExperiment) -> float | None:
    lowest = None
    for row in sorted(held, key=lambda r: -r["target_rev_s"]):
        stats = row["estimators"][label]
        speed = abs(row["mean_rad_s"])
        ok = (abs(stats["bias_pct"]) <= experiment.bias_limit_pct
              and stats["noise_rad_s"] <= experiment.noise_limit_pct / 100.0 * speed)
        if not ok:
            break
        lowest = row["target_rev_s"]
    return lowest
