"""Presets and beliefs: the named devices run every scene's first command, a configuration starts
from one and changes some keys, and the motor model the estimators believe is configured, recorded,
replayed and studied from the command line alone."""

from __future__ import annotations

import dataclasses
import json
import math
from pathlib import Path

import pytest

from estimation.errors import ConfigError
from haptics import DeviceConfig, dump_config, load_config
from haptics.cli.main import main
from haptics.device.beliefs import Belief, EstimatorVariant, parse_believe
from haptics.device.config import believing, config_from_dict, device_from_properties, flat_config, from_preset
from haptics.device.presets import PRESETS, preset_table, preset_text
from haptics.record.replay import read_recording

ROOT = Path(__file__).resolve().parents[3]

#: An RE 40-class motor whose estimators believe R 15 % high.
RE40_R_HIGH = ROOT / "examples" / "re40-r-high.toml"


def test_paper_bench_is_the_built_in_device():
    assert from_preset("paper-bench") == DeviceConfig()


@pytest.mark.parametrize("name", PRESETS)
def test_each_preset_names_its_sources_and_the_presets_page_its_motor(name):
    """The file's comments give its sources; the documentation's table gives its motor's R and K
    as the file has them."""
    text = preset_text(name)
    assert "# Sources:" in text
    motor = preset_table(name)["motor"]
    page = (ROOT / "docs" / "presets.md").read_text()
    row = next(line for line in page.splitlines() if line.startswith(f"| `{name}` |"))
    if name != "modern-board":  # "the same RE 25"
        assert f"{motor['resistance_ohm']:g} ohm" in row
        assert f"{1e3 * motor['torque_constant_NmA']:g} mN m/A" in row


@pytest.mark.parametrize("name", PRESETS)
def test_haptics_run_wall_runs_on_every_preset(name, capsys):
    """The wall on each preset: no fault, never at the current limit (a stable wall), and
    `haptics config --preset` prints the device it ran."""
    assert main(["run", "wall", "--preset", name, "--duration", "1", "--shadow", "encoder", "--json"]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["faults"]["ticks"] == 0
    assert summary["torque"]["saturated_ticks"] == 0
    assert summary["contacts"]["count"] == 1
    assert main(["config", "--preset", name]) == 0
    assert capsys.readouterr().out == dump_config(from_preset(name))


def test_a_preset_keeps_the_sections_it_does_not_give():
    """The steer-by-wire wheel stays a wheel on an RE 40; the Hapkit brings its own capstan."""
    from haptics.scenarios.catalog import scenario

    wheel = scenario("steer-by-wire").device
    assert from_preset("re40", wheel).mechanism == wheel.mechanism
    assert from_preset("re40", wheel).motor.resistance_ohm == 0.316
    assert from_preset("hapkit", wheel).mechanism.transmission_ratio == 17.45
    assert from_preset("re40", wheel).hand == wheel.hand


def test_a_file_starts_from_a_preset_and_changes_some_keys(tmp_path):
    path = tmp_path / "device.toml"
    path.write_text('preset = "re40"\n\n[encoder]\ncounts_per_rev = 2048\ntimer_resolution_s = 1e-6\n')
    config = load_config(path)
    assert config == dataclasses.replace(from_preset("re40"), encoder=config.encoder)
    assert config.encoder.counts_per_rev == 2048
    with pytest.raises(ConfigError, match=r"^preset = 're41': expected one of paper-bench, modern-board"):
        config_from_dict({"preset": "re41"})


def test_a_factor_follows_the_plant_and_a_value_does_not():
    r_high = config_from_dict({"preset": "re40", "estimators": {"model": {"resistance_ohm": "1.15x"}}})
    assert r_high.estimator_setup().resistance_ohm == pytest.approx(1.15 * 0.316)
    assert r_high.plant_setup().resistance_ohm == 0.316
    # the same beliefs laid over another motor: the factor follows it
    over_re25 = dataclasses.replace(r_high, motor=DeviceConfig().motor)
    assert over_re25.estimator_setup().resistance_ohm == pytest.approx(1.15 * 2.32)
    k_fixed = believing(DeviceConfig(), {"torque_constant_NmA": 0.0302})
    assert k_fixed.estimator_setup().torque_constant_NmA == 0.0302
    assert dataclasses.replace(k_fixed, motor=from_preset("re40").motor).estimator_setup().torque_constant_NmA == 0.0302


@pytest.mark.parametrize(("table", "message"), [
    ({"resistance_ohm": "1.15"}, "estimators.model.resistance_ohm = '1.15': expected a value in ohm from 0.0001 to "
                                 "10000, or a factor from 0.001 to 1000"),
    ({"resistance_ohm": "-1x"}, "estimators.model.resistance_ohm = '-1x': expected a value in ohm from 0.0001 to "
                                "10000, or a factor from 0.001 to 1000"),
    ({"resistance_ohm": 0.0}, "estimators.model.resistance_ohm = 0.0: expected a value from 0.0001 to 10000"),
    ({"inductance": 1e-4}, "estimators.model.inductance = 0.0001: expected no such key; the believed model takes"),
    ("1.15x", "estimators.model = '1.15x': expected a table of believed constants"),
])
def test_a_bad_belief_is_refused_naming_its_key(table, message):
    with pytest.raises(ConfigError) as error:
        config_from_dict({"estimators": {"model": table}})
    assert str(error.value).startswith(message)


def test_beliefs_and_variants_round_trip_through_a_file_and_a_recording(tmp_path):
    config = config_from_dict({"preset": "hapkit", "estimators": {
        "model": {"resistance_ohm": "1.15x", "inductance_H": 1e-3},
        "variants": {"current R-5%": {"estimator": "current", "cutoff_Hz": 50.0, "model": {"resistance_ohm": "0.95x"}},
                     "encoder": {"estimator": "encoder"}}}})
    assert config.beliefs.inductance_H == Belief(1e-3, relative=False)
    assert [v.label for v in config.variants] == ["current R-5%", "encoder"]
    path = tmp_path / "device.toml"
    path.write_text(dump_config(config, include_hand=False))
    assert load_config(path) == config
    recorded = dataclasses.replace(config, variants=())
    assert device_from_properties(flat_config(recorded)) == recorded
    assert flat_config(config)["estimators.model.resistance_ohm"] == "1.15x"


@pytest.mark.parametrize(("variants", "message"), [
    ({"x": {"estimator": "curent"}}, "estimators.variants.x.estimator = 'curent': expected a registered estimator"),
    ({"x": {"estimator": "current", "cutof_Hz": 50.0}}, "estimators.variants.x.cutof_Hz = 50.0: expected no such key"),
    ({"x": {"estimator": "current", "cutoff_Hz": 600.0}},
     "estimators.variants.x.cutoff_Hz = 600.0: expected a frequency below Nyquist"),
    ({"x": {"estimator": "encoder", "model": {"resistance_ohm": "x"}}},
     "estimators.variants.x.model.resistance_ohm = 'x': expected a value in ohm"),
])
def test_a_bad_variant_is_refused_naming_its_key(variants, message):
    with pytest.raises(ConfigError) as error:
        config_from_dict({"estimators": {"variants": variants}})
    assert str(error.value).startswith(message)


def test_the_believe_option_parses_short_and_long_keys():
    assert parse_believe("R=1.15x, inductance_H=8e-5,K=0.0302") == {
        "resistance_ohm": "1.15x", "inductance_H": 8e-5, "torque_constant_NmA": 0.0302}
    with pytest.raises(ConfigError, match=r"^believe = 'Q=1': expected KEY=VALUE"):
        parse_believe("Q=1")


@pytest.mark.parametrize(("argv", "message"), [
    (["--believe", "Q=1"], "haptics: error: argument --believe: believe = 'Q=1': expected KEY=VALUE"),
    (["--preset", "re41"], "haptics: error: argument --preset: invalid choice: 're41'"),
])
def test_a_malformed_belief_or_an_unknown_preset_is_a_usage_error(argv, message, capsys):
    with pytest.raises(SystemExit) as stop:
        main(["run", "wall", "--duration", "0.1", *argv])
    assert stop.value.code == 2
    err = capsys.readouterr().err
    assert err.startswith(message) and err.count("\n") == 1


def test_a_bad_believed_value_is_refused_in_one_line(capsys):
    assert main(["run", "wall", "--duration", "0.1", "--believe", "R=-1x"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("haptics: error: believe.resistance_ohm = '-1x': expected a value in ohm")
    assert err.count("\n") == 1


def _method1_bias_pct(config: DeviceConfig, speed_rad_s: float, factor: float) -> float:
    """Method 1's bias believing R ``factor`` times the motor's at a held speed: its current is
    the friction's, i = (b w + tau_c) / K, and w_hat - w = -(factor - 1) R i / K."""
    m = config.motor
    i = (m.viscous_friction_Nms * speed_rad_s + m.coulomb_friction_Nm) / m.torque_constant_NmA
    return -100.0 * (factor - 1.0) * m.resistance_ohm * i / m.torque_constant_NmA / speed_rad_s


def test_an_re40_believing_r_15_percent_high_runs_through_run_experiment_and_replay(tmp_path, capsys):
    """From the command line alone: the run records what its estimators believed, the replay
    re-estimates with it to the last bit and, believing the motor's own R, errs less; the velocity
    experiment's method 1 is biased by the wrong R as the motor equation says (-2.5 % at 1 rev/s,
    within 0.3 % for its noise and the dynamometer's residual)."""
    path = RE40_R_HIGH
    rrd = tmp_path / "re40.rrd"
    assert main(["run", "wall", "--config", str(path), "--record", str(rrd), "--shadow", "encoder", "--json"]) == 0
    capsys.readouterr()
    recording = read_recording(rrd)
    assert recording.estimator_setup().resistance_ohm == pytest.approx(1.15 * 0.316)
    assert recording.config["estimators.model.resistance_ohm"] == "1.15x"
    assert recording.config["motor.resistance_ohm"] == 0.316

    replays = {}
    for believe in ((), ("--believe", "R=1x")):
        assert main(["replay", str(rrd), "--estimator", "current", "--json", *believe]) == 0
        replays[believe] = json.loads(capsys.readouterr().out)["reestimated"]
    live, own = replays[()], replays[("--believe", "R=1x")]
    assert live["setup"]["resistance_ohm"] == pytest.approx(1.15 * 0.316)
    assert live["max_abs_difference_from_live_rad_s"] == 0.0
    assert own["setup"]["resistance_ohm"] == 0.316
    assert own["events"][0]["rms_error_rad_s"] < 0.5 * live["events"][0]["rms_error_rad_s"]

    out = tmp_path / "ve"
    assert main(["velocity-experiment", "--config", str(path), "--speeds", "1", "--hold", "1", "--out", str(out),
                 "--json"]) == 0
    result = json.loads(capsys.readouterr().out)
    assert result["estimators"]["current"]["believed"]["resistance_ohm"] == pytest.approx(1.15 * 0.316)
    bias = result["held"][0]["estimators"]["current"]["bias_pct"]
    expected = _method1_bias_pct(from_preset("re40"), 2 * math.pi, 1.15)
    assert expected == pytest.approx(-2.5, abs=0.1)
    assert bias == pytest.approx(expected, abs=0.3)


def test_the_believe_option_reaches_the_velocity_experiment_and_a_variant_keeps_its_own(tmp_path, capsys):
    """--believe after a file: every variant believes it but for what a variant sets itself."""
    path = tmp_path / "variants.toml"
    path.write_text('preset = "re40"\n[estimators.variants.current]\nestimator = "current"\n'
                    '[estimators.variants."current R-5%"]\nestimator = "current"\n'
                    'model = { resistance_ohm = "0.95x" }\n')
    assert main(["velocity-experiment", "--config", str(path), "--believe", "R=1.15x,K=1.01x", "--speeds", "1",
                 "--hold", "0.3", "--out", str(tmp_path / "ve"), "--json"]) == 0
    result = json.loads(capsys.readouterr().out)
    believed = {x: e["believed"] for x, e in result["estimators"].items()}
    assert list(believed) == ["current", "current R-5%"]
    assert believed["current"]["resistance_ohm"] == pytest.approx(1.15 * 0.316)
    assert believed["current R-5%"]["resistance_ohm"] == pytest.approx(0.95 * 0.316)
    assert believed["current R-5%"]["torque_constant_NmA"] == pytest.approx(1.01 * 0.0302)


def test_a_variant_made_in_python_takes_a_beliefs_table():
    variant = EstimatorVariant("fused R+20%", "fused", model={"resistance_ohm": "1.2x"})
    config = from_preset("modern-board")
    assert config.estimator_setup(variant.beliefs(config)).resistance_ohm == pytest.approx(1.2 * 2.32)
    with pytest.raises(ConfigError, match=r"^resistance_ohm = '1\.2': expected"):
        EstimatorVariant("x", "fused", model={"resistance_ohm": "1.2"})
