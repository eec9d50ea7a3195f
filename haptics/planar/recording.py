"""Recording a planar run to Rerun: the joint signals per axis, the end effector, the proxy and
the coupling as time series, and the device and its world in 2-D.

The file's lock, the blocks, their integrity checks, their flush and the sidecar, the events and
the properties are :class:`haptics.record.recorder.BlockRecorder`'s, as for the rotary device;
this module adds the planar entities (all on the ``tick`` and ``time`` timelines), the scalar
ones and the per-tick 2-D points checked with each block:

* ``signals/position``: the joint angles from the encoders and the true ones (rad);
* ``signals/speed/axis0``, ``signals/speed/axis1``: per axis the true joint speed and every
  estimator's (rad/s at the joint);
* ``signals/torque``: per axis the renderer's torque ``J^T F`` and the torque written (N m);
* ``signals/end_effector``: the end effector from the encoders, the true one, and the proxy (m);
* ``signals/velocity``: the end effector's estimated velocity ``J qdot_hat`` (m/s);
* ``signals/coupling``: the force on the device (N) and the coupling's stretch
  ``|p - p_proxy|`` (m); ``signals/coupling/contacts``: a marker at each contact's onset (its
  peak force);
* ``signals/energy``: the observed energy per axis and at the coupling port, the true energy
  into the device, and what the passivity controllers dissipated (J);
* ``signals/state``: per axis the controller's alpha (N m s/rad), the contact's stretch (m) and
  joint-space depth (rad), the fault code, per axis the driver command (A or V);
* ``signals/world``: the world's own touches during each tick, a bit per kind
  (:meth:`scenes.planar_worlds.PlanarWorld.event_kinds`; the ``world`` property names them);
* ``samples/axis0``, ``samples/axis1``: per axis the raw sample, ``t_s``, counts, current,
  voltage, edge time (for offline re-estimation);
* ``plane``: the 2-D view's space, y mirrored (Rerun draws 2-D views with y down; the device
  is seen from above with y up), metres. Static, logged once: ``plane/world/walls`` (the
  world's segments, their radii), ``plane/world/workspace`` (the rendering rectangle),
  ``plane/device/motors`` (the two motor axes). Per tick: ``plane/world/proxy``,
  ``plane/device/end_effector`` (from the encoders) and each movable object
  (``plane/world/objects/0``: the puck); every ``pose_every`` ticks ``plane/device/links``,
  the five bars from the encoders' joint angles;
* ``events/contacts``: one row per contact at its onset, from the loop's trackers of
  :mod:`haptics.loop.contacts`: the joint-space event (peak torque, depth, energies, controller
  ticks) with the plane's peak force (N) and largest stretch (m), each estimator's rms joint
  speed error over both axes during it, and a text line; ``events/faults`` as the rotary's.

Properties: the rotary's (each motor's ``config``, ``estimator_setup``, ``run``), ``planar``,
the linkage, the home pose and the coupling's gains, and ``world``: the world's name and what each
bit of ``signals/world`` is (``bit0``, ``bit1``, ...).
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any

import numpy as np
import rerun as rr
from numpy.typing import NDArray

from haptics.loop.contacts import ContactEvent, ContactTracker
from haptics.planar.kinematics import FiveBar
from haptics.record.layouts import PLANAR, PLANAR_SIGNALS, planar_blueprint
from haptics.record.recorder import BlockRecorder, RecordingParams

if TYPE_CHECKING:  # annotations only: a replay needs neither pymunk nor the device
    from haptics.link.stats import LinkStats
    from haptics.loop.safety import Fault
    from haptics.planar.coupling import CouplingParams
    from haptics.planar.device import PlanarDeviceParams
    from scenes.planar_worlds import PlanarWorld

__all__ = ["PlanarRecorder"]

_NAMES = {
    "signals/position": ["q0 (encoder)", "q1 (encoder)", "q0 (true)", "q1 (true)"],
    "signals/torque": ["tau0 rendered", "tau1 rendered", "tau0 written", "tau1 written"],
    "signals/end_effector": ["x (encoder)", "y (encoder)", "x (true)", "y (true)", "proxy x", "proxy y"],
    "signals/velocity": ["vx (estimated)", "vy (estimated)"],
    "signals/coupling": ["force x", "force y", "stretch"],
    "signals/energy": ["observed axis 0", "observed axis 1", "observed coupling port", "true",
                       "dissipated by controllers"],
    "signals/state": ["alpha axis 0", "alpha axis 1", "contact stretch", "contact depth (joints)", "fault code",
                      "command axis 0 (A or V)", "command axis 1 (A or V)"],
}
#: The world's touches per tick.
_WORLD = "signals/world"
# colours of the 2-D view (RGB)
_WALL, _LINK, _EFFECTOR, _PROXY, _OBJECT = (90, 90, 95), (150, 150, 165), (230, 75, 50), (60, 120, 220), (60, 170, 90)
# drawn sizes (m): the links' half-width, the motor axes', the end effector's (inside the 4 mm proxy)
_LINK_RADIUS_M, _MOTOR_RADIUS_M, _EFFECTOR_RADIUS_M = 0.0015, 0.005, 0.003


class PlanarRecorder(BlockRecorder):
    """Records a run of the planar loop (:class:`haptics.planar.loop.PlanarLoop`; module docstring).

    Parameters
    ----------
    params : RecordingParams
        Where and how to record; ``pose_every`` decimates the links.
    run_properties : dict of str to object
        The run's settings.
    device : PlanarDeviceParams
        The pantograph (each motor's configuration, the linkage, the home pose, the workspace).
    coupling : CouplingParams
        The coupling's gains and substeps (recorded).
    world : PlanarWorld
        The pymunk world the run renders: its segments, objects and proxy are drawn.
    """

    layout = PLANAR
    contact_marker = "signals/coupling/contacts"

    def __init__(self, params: RecordingParams, run_properties: dict[str, Any], device: PlanarDeviceParams,
                 coupling: CouplingParams, world: PlanarWorld) -> None:
        super().__init__(params, device.motors, run_properties)
        self._world = world
        self._kin = FiveBar(device.linkage)
        self._half_d = 0.5 * device.linkage.motor_spacing_m
        self._workspace = device.workspace
        link = device.linkage
        self.rec.send_property("planar", rr.AnyValues(
            proximal_m=link.proximal_m, distal_m=link.distal_m, motor_spacing_m=link.motor_spacing_m,
            singular_det=link.singular_det, home_x_m=device.home_x_m, home_y_m=device.home_y_m,
            coupling_stiffness_N_m=coupling.stiffness_N_m, coupling_damping_Ns_m=coupling.damping_Ns_m,
            substeps=coupling.substeps))
        self.rec.send_property("world", rr.AnyValues(name=world.name, **{f"bit{i}": kind for i, kind in
                                                                          enumerate(world.event_kinds())}))
        # the 2-D points sent per tick: entity, and the columns of its x and y
        self._points = {"plane/world/proxy": ("proxy_x_m", "proxy_y_m"), "plane/device/end_effector": ("x_m", "y_m"),
                        **{f"plane/world/objects/{i}": (f"object{i}_x_m", f"object{i}_y_m")
                           for i in range(len(world.object_radii()))}}

    def start(self, columns: dict[str, list], speeds: dict[str, Any], contacts: ContactTracker,
              faults: list[tuple[int, Fault]], has_truth: bool, link: LinkStats | None = None, *,
              task_contacts: ContactTracker) -> None:
        """As :meth:`BlockRecorder.start`, with ``speeds`` per estimator a pair of per-axis
        columns and ``columns`` holding ``counts0``, ``counts1``, ``fault`` and the objects'
        ``object{i}_x_m``, ``object{i}_y_m``; ``task_contacts`` is the plane's contact tracker,
        whose peak force and stretch join each joint-space event."""
        self._task = task_contacts
        super().start(columns, speeds, contacts, faults, has_truth, link)

    # -- static content -----------------------------------------------------------------------

    def _send_static(self) -> None:
        rec = self.rec
        for entity, series in _NAMES.items():
            rec.log(entity, rr.SeriesLines(names=series), static=True)
        for entity in PLANAR.speeds:
            rec.log(entity, rr.SeriesLines(names=["true", *self._speeds]), static=True)
        rec.log(_WORLD, rr.SeriesLines(names=["touches (a bit per kind)"]), static=True)
        rec.log(self.contact_marker, rr.SeriesPoints(markers=["diamond"], marker_sizes=[6.0]), static=True)
        # the 2-D view's space: metres, y mirrored so that the plane is seen from above
        rec.log("plane", rr.Transform3D(scale=[1.0, -1.0, 1.0]), static=True)
        segments = self._world.segments()
        rec.log("plane/world/walls", rr.LineStrips2D([[a, b] for a, b, _ in segments],
                                                     radii=[r for _, _, r in segments], colors=[_WALL]), static=True)
        ws = self._workspace
        rec.log("plane/world/workspace", rr.Boxes2D(mins=[[ws.x_min_m, ws.y_min_m]],
                                                    sizes=[[ws.x_max_m - ws.x_min_m, ws.y_max_m - ws.y_min_m]],
                                                    colors=[_LINK]), static=True)
        motors = [[-self._half_d, 0.0], [self._half_d, 0.0]]
        rec.log("plane/device/motors", rr.Points2D(motors, radii=[_MOTOR_RADIUS_M], colors=[_LINK]), static=True)
        # what moves: its look here, its positions per block
        rec.log("plane/device/links", rr.LineStrips2D.from_fields(radii=[_LINK_RADIUS_M], colors=[_LINK]), static=True)
        rec.log("plane/device/end_effector", rr.Points2D.from_fields(radii=[_EFFECTOR_RADIUS_M], colors=[_EFFECTOR]),
                static=True)
        rec.log("plane/world/proxy", rr.Points2D.from_fields(radii=[self._world.params.proxy_radius_m],
                                                             colors=[_PROXY]), static=True)
        for i, radius in enumerate(self._world.object_radii()):
            rec.log(f"plane/world/objects/{i}", rr.Points2D.from_fields(radii=[radius], colors=[_OBJECT]), static=True)
        rec.send_blueprint(planar_blueprint())

    # -- the blocks ---------------------------------------------------------------------------

    def _parts(self) -> list[str]:
        return [*PLANAR_SIGNALS, *PLANAR.speeds, _WORLD, *self._points, "plane/device/links"]

    def _values(self, part: str, a: int, b: int) -> NDArray[np.float64]:
        c = self._columns
        derived: dict[str, NDArray[np.float64]] = {}
        if part == "signals/end_effector":
            # the true end effector from the true joint angles, as the loop computes it after its ticks
            derived["true_x_m"], derived["true_y_m"] = self._kin.positions(np.array(c["true_q0_rad"][a:b]),
                                                                           np.array(c["true_q1_rad"][a:b]))
        elif part == "signals/coupling":
            # |p - p_proxy|
            derived["stretch_m"] = np.hypot(np.subtract(c["x_m"][a:b], c["proxy_x_m"][a:b]),
                                            np.subtract(c["y_m"][a:b], c["proxy_y_m"][a:b]))
        return np.array([derived[n] if n in derived else c[n][a:b] for n in PLANAR_SIGNALS[part]],
                        dtype=np.float64).T

    def _send_entity(self, part: str, a: int, b: int, ticks: NDArray[np.int64]) -> None:
        rec, c = self.rec, self._columns
        if part in PLANAR.speeds:
            axis = PLANAR.speeds.index(part)
            data = np.empty((b - a, 1 + len(self._speeds)))
            data[:, 0] = c[f"true_speed{axis}_rad_s"][a:b]
            for j, v in enumerate(self._speeds.values(), start=1):
                data[:, j] = v[axis][a:b]
            data[:, 1:] /= self._ratio
            self._send_scalars(part, ticks, data)
        elif part == _WORLD:
            self._send_scalars(part, ticks, np.array(c["world_state"][a:b], dtype=np.float64).reshape(-1, 1))
        elif part == "plane/device/links":  # drawn only, not checked
            every = self.params.pose_every
            first = -(-a // every) * every
            sel = np.arange(first, b, every)
            if sel.size:
                strips = self._kin.outline(np.array(c["q0_rad"][first:b:every]), np.array(c["q1_rad"][first:b:every]))
                rec.send_columns(part, indexes=self._index(sel), columns=rr.LineStrips2D.columns(strips=strips))
        else:
            x, y = self._points[part]
            # as Rerun stores them: float32, one point per tick
            positions = np.column_stack([c[x][a:b], c[y][a:b]]).astype(np.float32)
            self._note_check(part, ticks, positions)
            rec.send_columns(part, indexes=self._index(ticks), columns=rr.Points2D.columns(positions=positions))

    def _contact_row(self, event: ContactEvent) -> tuple[dict[str, Any], str, float]:
        task = {e.onset_tick: e for e in self._task.events}.get(event.onset_tick)
        force, stretch = (task.peak_torque_Nm, task.max_depth_rad) if task is not None else (math.nan, math.nan)
        values = {k: (-1 if v is None else v) for k, v in event.to_json().items()}
        values.update(peak_force_N=force, max_stretch_m=stretch)
        values.update({f"error_rms.{name}": err for name, err in self._contact_errors(event).items()})
        text = (f"contact {event.index}: tick {event.onset_tick}, {event.duration_s:.3f} s, peak {force:.3f} N "
                f"({event.peak_torque_Nm * 1e3:.2f} mN m), stretch {stretch * 1e3:.2f} mm "
                f"({event.max_depth_rad * 1e3:.2f} mrad at the joints)")
        return values, text, force

    def _contact_errors(self, event: ContactEvent) -> dict[str, float]:
        """rms error of each estimator's joint speeds against the truth during the contact, over
        both axes."""
        onset = event.onset_tick
        release = event.release_tick or onset
        if release <= onset:
            return {}
        c = self._columns
        truth = [np.array(c[f"true_speed{axis}_rad_s"][onset:release]) for axis in (0, 1)]
        out = {}
        for name, (v0, v1) in self._speeds.items():
            err = np.concatenate([np.array(v0[onset:release]) / self._ratio - truth[0],
                                  np.array(v1[onset:release]) / self._ratio - truth[1]])
            out[name] = float(np.sqrt(np.mean(err * err)))
        return out
