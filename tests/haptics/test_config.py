"""TOML configuration: every bad key, section or value is a ConfigError that names the key."""

from __future__ import annotations

import subprocess
import sys

import pytest

from estimation import ConfigError
from haptics import DeviceConfig, HandParams, dump_config, load_config
from haptics.config import config_from_dict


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
        ("motor", "resistance_ohm", 0.0, "expected a number > 0"),
        ("motor", "resistance_ohm", -2.0, "expected a number > 0"),
        ("motor", "torque_constant_NmA", 0.0, "expected a number > 0"),
        ("motor", "torque_constant_NmA", -0.0234, "expected a number > 0"),
        ("driver", "duty_bits", 2000, "expected an integer from 1 to 32"),
        ("current_sensor", "adc_bits", 2000, "expected an integer from 0 to 32"),
        ("simulation", "physics_step_s", 0.001, "expected at most tick_s / 10"),
        ("motor", "inductance_H", -1e-4, "expected a number >= 0"),
        ("motor", "rotor_inertia_kgm2", "heavy", "expected a real number"),
        ("encoder", "counts_per_rev", 0, "expected an integer >= 1"),
        ("encoder", "counts_per_rev", 1024.5, "expected an integer >= 1"),
        ("current_sensor", "noise_rms", -0.01, "expected a number >= 0"),
        ("voltage_sensor", "noise_rms", -0.01, "expected a number >= 0"),
        ("current_sensor", "oversampling", 0, "expected an integer >= 1"),
        ("driver", "mode", "torque", "expected one of voltage, current"),
        ("driver", "supply_V", 0.0, "expected a number > 0"),
        ("driver", "duty_bits", 0, "expected an integer >= 1"),
        ("driver", "dead_time_s", -1e-6, "expected a number >= 0"),
        ("mechanism", "transmission_ratio", 0.0, "expected a number > 0"),
        ("hand", "stiffness_Nm_rad", -1.0, "expected a number >= 0"),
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
