"""The device side of the haptics framework: motor, driver and sensor models, the simulated
device (a MuJoCo plant), and the experiments and command line built on them."""

from haptics.config import DeviceConfig, SimulationParams, dump_config, load_config
from haptics.device import SimulatedDevice
from haptics.driver import DriveMode, DriverParams
from haptics.hand import HandParams, Push, Sinusoid, SpeedHold, SpeedRamp, Still
from haptics.mechanism import MechanismParams
from haptics.motor import DCMotorParams
from haptics.sensors import AnalogSensorParams, EncoderParams

__all__ = [
    "AnalogSensorParams",
    "DCMotorParams",
    "DeviceConfig",
    "DriveMode",
    "DriverParams",
    "EncoderParams",
    "HandParams",
    "MechanismParams",
    "Push",
    "SimulatedDevice",
    "SimulationParams",
    "Sinusoid",
    "SpeedHold",
    "SpeedRamp",
    "Still",
    "dump_config",
    "load_config",
]
