"""A scenario's haptic loop over a device link: the scene on the host, the device a board."""

from __future__ import annotations

from typing import TYPE_CHECKING

import mujoco

from estimation.errors import ConfigError
from haptics.config import DeviceConfig
from haptics.device import device_mjcf
from haptics.loop import HapticLoop, LoopParams
from haptics.scenarios import Scenario
from haptics.serial_device import LinkParams, SerialDevice

if TYPE_CHECKING:
    from haptics.recording import RecordingParams

__all__ = ["link_loop", "serial_port"]


def serial_port(device: str) -> str | None:
    """The port of ``--device serial:PORT``, ``None`` for ``sim``.

    Raises
    ------
    ConfigError
        For anything else.
    """
    if device == "sim":
        return None
    kind, _, port = device.partition(":")
    if kind != "serial" or not port:
        raise ConfigError("device", device, "sim or serial:PORT")
    return port


def link_loop(sc: Scenario, port: str, params: LoopParams, *, config: DeviceConfig,
              recording: RecordingParams | None = None, link: LinkParams | None = None) -> HapticLoop:
    """The loop of ``sc`` on the board at ``port`` (which must be the device ``config``).

    The scene's geometry is compiled with the device's model for the recording's 3D view, as on
    the simulated device; there is no truth. Close ``loop.device`` when done.

    Raises
    ------
    ConfigError
        If the port does not open, no board answers, or the board is not ``config``.
    """
    device = SerialDevice(port, config, link)
    model = mujoco.MjModel.from_xml_string(device_mjcf(config, 1, sc.scene_mjcf()))
    scene = sc.build(config.simulation.tick_s)
    scene.place(model)
    recorder = None
    if recording is not None:
        from haptics.recording import Recorder

        run = {"scene": sc.name, "device": f"serial:{port}", **params.describe()}
        recorder = Recorder(recording, config, run, model)
    try:
        return HapticLoop(device, config, scene, params, recorder=recorder)
    except ConfigError:
        device.close()
        raise
