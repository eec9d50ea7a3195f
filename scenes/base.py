"""What every scene is: a virtual environment that turns the handle's state into a torque."""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from pathlib import Path
from typing import ClassVar

import mujoco

__all__ = ["Scene"]


class Scene(ABC):
    """A virtual environment rendered on a rotary handle.

    A scene is a pair: an MJCF file (:attr:`mjcf_path`) whose ``<worldbody>`` holds the
    geometry a viewer or a replay shows, merged into the device's model, and this Python object,
    which computes the torque. It sees only the handle's angle and speed that the loop gives it,
    never the loop or the device.

    :meth:`render` is called exactly once per tick; a scene with dynamics of its own (the
    steer-by-wire vehicle) advances them by one tick there.
    """

    #: Name of the scene on the command line.
    name: ClassVar[str]
    #: The scene's MJCF file.
    mjcf_path: ClassVar[Path]

    def __init__(self, dt_s: float) -> None:
        self.dt_s = dt_s
        #: How deep the handle is in the scene's contact region (rad, 0 outside), after render.
        self.contact_depth_rad = 0.0

    @classmethod
    def mjcf(cls) -> str:
        """The text of the scene's MJCF file."""
        return cls.mjcf_path.read_text()

    @staticmethod
    def turn(model: mujoco.MjModel, body: str, angle_rad: float) -> None:
        """Turn the named body of ``model`` about the device's axis (z) to ``angle_rad``."""
        half = 0.5 * angle_rad
        model.body(body).quat[:] = (math.cos(half), 0.0, 0.0, math.sin(half))

    def place(self, model: mujoco.MjModel) -> None:  # noqa: B027 - most scenes have nothing to place
        """Pose the scene's named geometry in a compiled ``model`` to match its parameters."""

    @abstractmethod
    def reset(self) -> None:
        """Back to the scene's initial state."""

    @abstractmethod
    def render(self, angle_rad: float, speed_rad_s: float) -> float:
        """The torque on the handle, N m, for its angle and speed this tick."""

    @property
    def in_contact(self) -> bool:
        """Whether the handle is in the scene's contact region."""
        return self.contact_depth_rad > 0.0
