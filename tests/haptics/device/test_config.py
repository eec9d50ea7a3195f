"""TOML configuration: every bad key, section or value is a ConfigError that names the key; the
estimators' tables, their round trip and their refusals through the command line."""

from __future__ import annotations

import dataclasses
import math
import pickle
import subprocess
import sys

import pytest

from estimation import (
    ConfigError,
    CurrentModelParams,
    FoawParams,
    FusedParams,
    KalmanCAParams,
    KalmanCVParams,
    LevantParams,
)
from estimation.registry import EstimatorParams
from haptics import DeviceConfig, HandParams, dump_config, load_config
from haptics.cli.main import main
from haptics.device.config import config_from_dict, estimators_from_properties, flat_config


def write(tmp_path, text: str):
    path = tmp_path / "device.toml"
    path.write_text(text)
    return path


def default_tables() -> dict:
    import tomllib

    return tomllib.loads(dump_config(DeviceConfig()))


def test_dump_then_load_round_trips(tmp_path):
    cfg = DeviceConfig(hand=HandParams())
    assert load_config(write(tmp_path, dump_config(cfg))) == cfg


def test_sections_left_out_take_defaults(tmp_path):
    assert load_config(write(tmp_path, "")) == DeviceConfig()


def test_sections_left_out_come_from_the_base(tmp_path):
    """haptics run keeps its scene's device (its hand, its mechanism) for what the file leaves out."""
    base = DeviceConfig(hand=HandParams(stiffness_Nm_rad=2.0))
    path = write(tmp_path, "[encoder]\ncounts_per_rev = 1024\ntimer_resolution_s = 1e-6\n")
    cfg = load_config(path, base=base)
    assert cfg.hand == base.hand and cfg.encoder.counts_per_rev == 1024


@pytest.mark.parametrize(
    ("section", "key", "value", "expected"),
    [
        ("motor", "resistance_ohm", 0.0, "expected a value from 0.0001 to 10000"),
        ("motor", "resistance_ohm", -2.0, "expected a value from 0.0001 to 10000"),
        ("motor", "torque_constant_NmA", 0.0, "expected a value from 1e-05 to 10"),
        ("motor", "torque_constant_NmA", -0.0234, "expected a value from 1e-05 to 10"),
        ("driver", "duty_bits", 2000, "expected an integer from 1 to 32"),
        ("current_sensor", "adc_bits", 2000, "expected an integer from 0 to 32"),
        ("simulation", "physics_step_s", 0.001, "expected at most tick_s / 10"),
        ("motor", "inductance_H", -1e-4, "expected a value from 1e-09 to 1"),
        ("motor", "rotor_inertia_kgm2", "heavy", "expected a real number"),
        ("encoder", "counts_per_rev", 0, "expected an integer >= 1"),
        ("encoder", "counts_per_rev", 1024.5, "expected an integer >= 1"),
        ("current_sensor", "noise_rms", -0.01, "expected a number >= 0"),
        ("voltage_sensor", "noise_rms", -0.01, "expected a number >= 0"),
        ("current_sensor", "oversampling", 0, "expected an integer >= 1"),
        ("driver", "mode", "torque", "expected one of voltage, current"),
        ("driver", "supply_V", 0.0, "expected a value from 0.001 to 10000"),
        ("driver", "duty_bits", 0, "expected an integer >= 1"),
        ("driver", "dead_time_s", -1e-6, "expected a number >= 0"),
        ("mechanism", "transmission_ratio", 0.0, "expected a value from 0.001 to 10000"),
        ("hand", "stiffness_Nm_rad", -1.0, "expected a value from 0 to 1e+18"),
        ("simulation", "physics_step_s", 3e-4, "expected a step that divides tick_s"),
        ("simulation", "tick_s", float("nan"), "expected a finite number"),
    ],
)
def test_bad_value_names_section_and_key(section, key, value, expected):
    tables = default_tables()
    tables.setdefault(section, {f: v for f, v in vars(HandParams()).items()})
    tables[section][key] = value
    with pytest.raises(ConfigError) as info:
        config_from_dict(tables)
    message = str(info.value)
    assert message.startswith(f"{section}.{key} = {value!r}: ")
    assert expected in message
    assert info.value.key == f"{section}.{key}"


def test_unknown_key_is_named(tmp_path):
    with pytest.raises(ConfigError, match=r"^motor\.resistence_ohm = 2\.0: expected no such key; \[motor\] takes"):
        load_config(write(tmp_path, dump_config(DeviceConfig()).replace("resistance_ohm", "resistence_ohm")
                          .replace("[motor]", "[motor]\nresistance_ohm = 2.32", 1)
                          .replace("resistence_ohm = 2.32", "resistence_ohm = 2.0")))


def test_missing_key_is_named(tmp_path):
    text = "[motor]\nresistance_ohm = 3.0\n"
    with pytest.raises(ConfigError, match=r"^motor\.inductance_H = None: expected a value"):
        load_config(write(tmp_path, text))


def test_unknown_section_is_named(tmp_path):
    with pytest.raises(ConfigError, match=r"^moter = .*no such section"):
        load_config(write(tmp_path, "[moter]\nresistance_ohm = 3.0\n"))


def test_malformed_toml(tmp_path):
    with pytest.raises(ConfigError, match=r"^config = .*expected valid TOML"):
        load_config(write(tmp_path, "[motor\n"))


def test_missing_file(tmp_path):
    with pytest.raises(ConfigError, match=r"^config = .*expected a readable TOML file"):
        load_config(tmp_path / "nope.toml")


def test_command_line_reports_a_bad_config_in_one_line(tmp_path):
    path = write(tmp_path, "[encoder]\ncounts_per_rev = 0\ntimer_resolution_s = 1e-6\n")
    proc = subprocess.run([sys.executable, "-m", "haptics", "velocity-experiment", "--config", str(path),
                           "--out", str(tmp_path / "out")], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2
    assert proc.stderr == "haptics: error: encoder.counts_per_rev = 0: expected an integer >= 1\n"
    assert "Traceback" not in proc.stdout + proc.stderr


def test_command_line_prints_a_loadable_default_config(tmp_path):
    proc = subprocess.run([sys.executable, "-m", "haptics", "config"], capture_output=True, text=True, timeout=60)
    assert proc.returncode == 0
    assert load_config(write(tmp_path, proc.stdout)) == DeviceConfig(hand=HandParams())


# -- the estimators' tables ------------------------------------------------------------------------

FUSED_1E6 = "[estimators.fused]\nload_noise_Nm2_s = 1e-6\n"


def with_estimators(cfg: DeviceConfig, **params) -> DeviceConfig:
    return dataclasses.replace(cfg, estimators=cfg.estimators.replaced({k.replace("_", "-"): v
                                                                       for k, v in params.items()}))


def test_estimator_tables_round_trip(tmp_path):
    """Every kind of value an estimator takes (float, int, string, boolean, an infinite cut-off)
    is written by haptics config and read back equal."""
    cfg = with_estimators(DeviceConfig(hand=HandParams()),
                          fused=FusedParams(load_noise_Nm2_s=1e-6, adapt_resistance=False),
                          current=CurrentModelParams(cutoff_Hz=math.inf, order=2),
                          foaw=FoawParams(window_max=8, fit="best"),
                          kalman_cv=KalmanCVParams(process_noise_rad2_s3=250.0))
    text = dump_config(cfg)
    assert "[estimators.kalman-cv]\nprocess_noise_rad2_s3 = 250.0\n" in text
    assert "cutoff_Hz = inf\norder = 2\n" in text and "adapt_resistance = false\n" in text
    assert load_config(write(tmp_path, text)) == cfg


def test_an_estimator_table_gives_only_the_keys_it_changes(tmp_path):
    cfg = load_config(write(tmp_path, FUSED_1E6))
    assert cfg.estimators.fused == FusedParams(load_noise_Nm2_s=1e-6)
    assert cfg == with_estimators(DeviceConfig(), fused=FusedParams(load_noise_Nm2_s=1e-6))


def test_estimator_keys_left_out_come_from_the_base(tmp_path):
    base = with_estimators(DeviceConfig(), fused=FusedParams(offset_noise_V2_s=1e-3), levant=LevantParams(
        accel_bound_rad_s2=2000.0))
    cfg = load_config(write(tmp_path, FUSED_1E6), base=base)
    assert cfg.estimators.fused == FusedParams(load_noise_Nm2_s=1e-6, offset_noise_V2_s=1e-3)
    assert cfg.estimators.levant == base.estimators.levant


def test_a_configuration_with_estimator_parameters_pickles_and_hashes():
    """The Z-width sweep ships configurations to worker processes and keys on them."""
    cfg = with_estimators(DeviceConfig(), fused=FusedParams(load_noise_Nm2_s=1e-6))
    copy = pickle.loads(pickle.dumps(cfg))
    assert copy == cfg and hash(copy) == hash(cfg) and copy != DeviceConfig()


def test_every_estimator_of_a_configuration_is_made_with_its_parameters():
    cfg = with_estimators(DeviceConfig(), levant=LevantParams(accel_bound_rad_s2=2000.0))
    assert cfg.make_estimator("levant").params == LevantParams(accel_bound_rad_s2=2000.0)
    assert cfg.make_estimator("kalman-ca").params == KalmanCAParams()
    assert cfg.make_estimator("encoder").setup == cfg.estimator_setup()


ESTIMATOR_NAMES = "current, current-integral, encoder-filtered, encoder-window, foaw, levant, kalman-cv, " \
                  "kalman-ca, least-squares, time-stamp, fused"

BAD_ESTIMATOR_TABLES = [
    ("[estimators.fused]\nload_noise = 1e-4\n",
     "estimators.fused.load_noise = 0.0001: expected no such key; [estimators.fused] takes load_noise_Nm2_s, "
     "offset_noise_V2_s, current_noise_A, voltage_noise_V, adapt_resistance, adapt_time_s"),
    ("[estimators.fuzed]\nload_noise_Nm2_s = 1e-4\n",
     "estimators.fuzed = {'load_noise_Nm2_s': 0.0001}: expected a registered estimator, model or variants; "
     "[estimators.NAME] takes "
     f"NAME among {ESTIMATOR_NAMES}"),
    ("[estimators.encoder]\ncutoff_Hz = 50.0\n",
     "estimators.encoder = {'cutoff_Hz': 50.0}: expected an estimator with parameters, model or variants; "
     "[estimators.NAME] takes "
     f"NAME among {ESTIMATOR_NAMES}"),
    ("[estimators.fused]\nload_noise_Nm2_s = -1e-4\n",
     "estimators.fused.load_noise_Nm2_s = -0.0001: expected a value from 1e-30 to 1e+30 (a noise whose covariances "
     "stay finite numbers)"),
    ('[estimators.fused]\nadapt_resistance = "no"\n',
     "estimators.fused.adapt_resistance = 'no': expected true or false"),
    ("[estimators.foaw]\nwindow_max = 16.0\n", "estimators.foaw.window_max = 16.0: expected an integer >= 1"),
    ('[estimators.foaw]\nfit = "middle"\n', "estimators.foaw.fit = 'middle': expected 'end' or 'best'"),
    # only the device decides these: the 1 kHz tick's Nyquist frequency, and a window of a tick
    ("[estimators.encoder-filtered]\ncutoff_Hz = 600.0\n",
     "estimators.encoder-filtered.cutoff_Hz = 600.0: expected a frequency below Nyquist, 500.0 Hz"),
    ("[estimators.current]\norder = 3\n", "estimators.current.order = 3: expected 1 or 2"),
    ("[estimators.encoder-window]\nwindow_s = 1e-4\n",
     "estimators.encoder-window.window_s = 0.0001: expected at least one tick (0.001 s)"),
    ("[estimators]\nfused = 3\n", "estimators.fused = 3: expected a table of keys"),
    ("estimators = 3\n", "estimators = 3: expected a table of estimator tables, [estimators.NAME]"),
]


@pytest.mark.parametrize(("text", "message"), BAD_ESTIMATOR_TABLES)
def test_a_bad_estimator_table_is_refused_in_one_line_by_the_command_line(tmp_path, capsys, text, message):
    assert main(["config", "--config", str(write(tmp_path, text))]) == 2
    out = capsys.readouterr()
    assert out.out == ""
    assert out.err == f"haptics: error: {message}\n"


def test_haptics_run_refuses_a_bad_estimator_table_with_exit_status_2(tmp_path):
    path = write(tmp_path, "[estimators.levant]\naccel_bound_rad_s2 = 0.0\n")
    proc = subprocess.run([sys.executable, "-m", "haptics", "run", "wall", "--config", str(path)],
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2
    assert proc.stderr == "haptics: error: estimators.levant.accel_bound_rad_s2 = 0.0: expected a number > 0\n"
    assert proc.stdout == ""


def test_recorded_estimator_parameters_read_back(tmp_path):
    """A recording keeps the configuration flat (an infinity as the string "inf"); the replay's
    parameters come back from it equal, and a recording from before they were kept gives the
    defaults its run used."""
    cfg = with_estimators(DeviceConfig(), fused=FusedParams(load_noise_Nm2_s=1e-6),
                          current_integral=CurrentModelParams(cutoff_Hz=math.inf))
    flat = flat_config(cfg)
    assert flat["estimators.fused.load_noise_Nm2_s"] == 1e-6 and flat["motor.resistance_ohm"] == 2.32
    recorded = {k: str(v) if isinstance(v, float) and math.isinf(v) else v for k, v in flat.items()}
    assert estimators_from_properties(recorded) == cfg.estimators
    before = {k: v for k, v in recorded.items() if not k.startswith("estimators.")}
    assert estimators_from_properties(before) == EstimatorParams()
    with pytest.raises(ConfigError, match=r"^estimators\.fused\.load_noise = "):
        estimators_from_properties({**recorded, "estimators.fused.load_noise": 1.0})
