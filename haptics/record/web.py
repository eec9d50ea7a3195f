"""Serving a recording to Rerun's bundled web viewer: ``haptics replay FILE --web`` and
``haptics run SCENE --web``.

Two servers, both Rerun's, in this process: the recording's data on a gRPC server at
``port + 1``, and the viewer's page (HTML and WebAssembly) at ``port``. A person opens
:attr:`WebReplay.url` in a browser; the page connects to the gRPC server and shows the recording
with the blueprint of :mod:`haptics.record.layouts` (with an event, its ticks selected and shown
by every plot). Rerun 0.41 listens on every interface of the machine; nothing here is sent
anywhere but to a browser that connects.

The recording's chunks are sent as the file holds them. One series is added for the viewer,
never to the file: in a rotary recording's angle plot, each finished contact's wall face
(:func:`wall_faces`), the angle the contact entered through.

A file still being written (its sidecar ``FILE.rrd.flushed`` exists) is followed: every
:data:`POLL_S` the blocks flushed since are sent, and the viewer shows them as they arrive; it
is complete when its writer closes it (the sidecar goes, the footer is written). A file whose
writer was killed keeps its sidecar, and shows what was flushed.
"""

from __future__ import annotations

import errno
import shutil
import socket
import tempfile
import time
import warnings
from collections.abc import Callable
from pathlib import Path
from typing import Any
from urllib.parse import quote

import numpy as np
import rerun as rr
import rerun.blueprint as rrb

from estimation.errors import ConfigError, HapticsError
from haptics.record.layouts import PLANAR, ROTARY, SIGNALS, blueprint, planar_blueprint
from haptics.record.recorder import APPLICATION_ID, read_sidecar, sidecar_path
from haptics.record.replay import Recording, ReplayError, read_recording

__all__ = ["EVENT_MARGIN", "FACE_ENTITY", "POLL_S", "WebError", "WebReplay", "check_ports", "event_ticks",
           "viewer_blueprint", "wall_faces"]

#: Seconds between two looks at a file still being written.
POLL_S = 0.5
#: Ticks shown either side of a contact event.
EVENT_MARGIN = 200
#: Where each contact's wall face goes, ``FACE_ENTITY/INDEX``: under the angle plot's origin.
FACE_ENTITY = "signals/position/wall_face"
#: Ticks the wall face is drawn either side of its contact.
FACE_MARGIN = 100


class WebError(HapticsError):
    """The web viewer cannot be served; the message says why, in one line."""


def check_ports(port: int) -> None:
    """Raise :class:`WebError` unless ``port`` (the viewer's page) and ``port + 1`` (the
    recording's data) are free on every interface, where Rerun's servers listen."""
    for number, what in ((port, "the viewer's page"), (port + 1, "the recording's data, --port + 1")):
        with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as probe:
            # as Rerun's servers bind: a port left in TIME_WAIT is free
            probe.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
            try:
                probe.bind(("0.0.0.0", number))
            except OSError as error:
                why = "is in use" if error.errno == errno.EADDRINUSE else f"cannot be opened ({error.strerror})"
                raise WebError(f"port {number} ({what}) {why}: choose another with --port") from None


def event_ticks(recording: Recording, index: int) -> tuple[int, int]:
    """The ticks shown for contact event ``index``: from :data:`EVENT_MARGIN` before its onset to
    as many after its release (the recording's end for a contact still going on)."""
    events = recording.events
    if not events:
        raise ConfigError("event", index, f"no --event: {recording.path} has no contact events")
    if not 0 <= index < len(events):
        raise ConfigError("event", index, f"an event index from 0 to {len(events) - 1}")
    event = events[index]
    end = recording.ticks if event["release_tick"] < 0 else event["release_tick"]
    return max(0, event["onset_tick"] - EVENT_MARGIN), end + EVENT_MARGIN


def wall_faces(recording: Recording) -> dict[int, tuple[int, int, float]]:
    """Per finished contact of a rotary recording, its index: the first and last tick to draw its
    wall face at, and the face's angle (rad, the encoder's).

    The face is not recorded; the scene's contact depth is: the angle past the face, on the side
    the contact entered through. So the face is the angle less the depth, or plus it, whichever
    stays constant over the contact (a wall's face, an end stop, a region's edge).
    """
    if recording.layout is not ROTARY:
        return {}
    angle = recording.signals["signals/position"][1][:, 0]
    depth = recording.signals["signals/state"][1][:, SIGNALS["signals/state"].index("contact_depth_rad")]
    last = recording.ticks - 1
    faces = {}
    for event in recording.events:
        onset, release = event["onset_tick"], event["release_tick"]
        if release < 0:  # still going on: its face when it ends
            continue
        inside = slice(onset, max(release, onset + 1))
        theta, d = angle[inside], depth[inside]
        theta, d = theta[d > 0], d[d > 0]
        if theta.size == 0:
            continue
        face = min((theta - d, theta + d), key=lambda f: float(np.std(f)))
        faces[event["index"]] = (max(0, onset - FACE_MARGIN), min(last, release + FACE_MARGIN),
                                 float(np.median(face)))
    return faces


def viewer_blueprint(recording: Recording, ticks: tuple[int, int] | None = None, *,
                     follow: bool = False) -> rrb.Blueprint:
    """The blueprint a viewer shows ``recording`` with (rotary or planar), ``ticks`` selected, the
    true speed and the source's drawn over the shadows'."""
    if recording.layout is PLANAR:
        return planar_blueprint(ticks, follow=follow, speeds=1 + len(recording.estimators))
    return blueprint(ticks, follow=follow, speeds=1 + len(recording.estimators), scene=recording.scene_plots)


def _flushed(path: Path) -> int | None:
    """The size of a file's last completed block while it is being written, from its sidecar."""
    flushed = read_sidecar(path)
    try:
        return flushed[0] if flushed is not None and 0 < flushed[0] <= path.stat().st_size else None
    except OSError:
        return None


def _closed(path: Path) -> bool:
    """Whether a file was closed by its writer: it has its footer."""
    from rerun.chunk import RrdReader

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        try:
            RrdReader(path).store()
        except Exception:  # no footer: being written, or killed
            return False
    return True


class WebReplay:
    """One recording served to the web viewer (see the module docstring).

    Parameters
    ----------
    path : Path
        The ``.rrd`` file of ``haptics run --record``.
    port : int
        The viewer's page; the recording's data on ``port + 1``.
    event : int, optional
        Open the viewer on this contact event: its ticks selected in the time panel and shown by
        every plot.
    """

    def __init__(self, path: str | Path, port: int, event: int | None = None) -> None:
        self.path = Path(path)
        self.port = port
        self.event = event
        self.recording: Recording | None = None
        #: The ticks selected, for an event.
        self.ticks: tuple[int, int] | None = None
        #: Whether the file is complete and everything in it sent.
        self.complete = False
        self._stream: rr.RecordingStream | None = None
        self._folder = Path(tempfile.mkdtemp(prefix="haptics-web-"))
        self._sent: set[str] = set()  # chunk ids
        self._faces: dict[int, tuple[int, int, float]] = {}
        self._size = -1  # of the part of the file last sent

    @property
    def url(self) -> str:
        """The page to open: the viewer, connected to the recording's data."""
        data = f"rerun+http://127.0.0.1:{self.port + 1}/proxy"
        return f"http://127.0.0.1:{self.port}/?url={quote(data, safe='')}"

    @property
    def live(self) -> bool:
        """Whether the file is being written (or its writer was killed): its sidecar exists."""
        return sidecar_path(self.path).exists()

    # -- starting -------------------------------------------------------------------------------

    def open(self, wait: Callable[[], bool] | None = None,
             started: Callable[[str], Any] | None = None) -> Recording | None:
        """Read the file, start both servers, give ``started`` the URL, and send the file; the
        recording as read.

        Raises :class:`ReplayError` for a file that ``haptics replay`` refuses, with its one-line
        message, ``ConfigError`` for an event the recording does not have, and :class:`WebError`
        for a port in use; all before anything is served. With ``wait`` (a run starting to write
        the file), the servers start at once, and the file, absent or without a block yet, is
        read again every :data:`POLL_S` while ``wait()`` is true; ``None`` if it turns false
        first (the run stopped, or gone).
        """
        check_ports(self.port)
        recording, identity = None, None  # a run's file: a recording id of its own
        if wait is None:
            recording = read_recording(self.path)
            self.ticks = None if self.event is None else event_ticks(recording, self.event)
            identity = self._recording_id(self._snapshot())
        stream = rr.RecordingStream(APPLICATION_ID, recording_id=identity, send_properties=False)
        data = stream.serve_grpc(grpc_port=self.port + 1)
        self._stream = stream
        try:
            rr.serve_web_viewer(web_port=self.port, open_browser=False, connect_to=data)
        except RuntimeError as error:  # a port taken since the check
            raise WebError(f"port {self.port} (the viewer's page): {error}") from None
        if started is not None:
            started(self.url)
        if recording is None:
            assert wait is not None
            recording = self._first_block(wait)
            if recording is None:
                return None
            self.ticks = None if self.event is None else event_ticks(recording, self.event)
        source = self._snapshot()
        stream.send_blueprint(viewer_blueprint(recording, self.ticks, follow=self.live and self.ticks is None),
                              make_active=True, make_default=True)
        self._send(source, recording)
        return recording

    def _first_block(self, wait: Callable[[], bool]) -> Recording | None:
        while wait():
            try:
                return read_recording(self.path)
            except ReplayError:
                time.sleep(POLL_S)
        return None

    @staticmethod
    def _recording_id(source: Path) -> str:
        """The file's own recording id, the viewer's name for it."""
        from rerun.chunk import RrdReader

        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            return next(s.recording_id for s in RrdReader(source).recordings() if s.application_id == APPLICATION_ID)

    # -- sending ------------------------------------------------------------------------------

    def _snapshot(self) -> Path:
        """The part of the file that reads back: all of it, or, while it is being written, up to
        its last completed block (a copy of that prefix)."""
        size = _flushed(self.path)
        if size is None:
            self._size = self.path.stat().st_size
            return self.path
        copy = self._folder / self.path.name
        with self.path.open("rb") as src, copy.open("wb") as dst:
            dst.write(src.read(size))
        self._size = size
        return copy

    def update(self) -> bool:
        """Send what was flushed to a file still being written since it was last looked at;
        whether anything was. A complete file (:attr:`complete`) is not looked at again."""
        if self.complete:
            return False
        try:
            size = _flushed(self.path) if self.live else self.path.stat().st_size
        except OSError:  # the file is gone: what was sent stays
            return False
        if size is None or size == self._size:
            return False
        source = self._snapshot()
        try:
            recording = read_recording(source)
        except ReplayError:  # caught between a block's parts: the next look will do
            return False
        self._send(source, recording)
        return True

    def _send(self, source: Path, recording: Recording) -> None:
        from rerun.chunk import RrdReader

        stream = self._stream
        assert stream is not None
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            reader = RrdReader(source)
            store = next(s for s in reader.recordings() if s.application_id == APPLICATION_ID)
            new = [chunk for chunk in reader.stream(store=store) if chunk.id not in self._sent]
            rr.send_chunks(new, recording=stream)
            self._sent.update(chunk.id for chunk in new)
            self._send_faces(recording)
        recording.path = self.path
        self.recording = recording
        self.complete = source == self.path and not self.live and _closed(self.path)

    def _send_faces(self, recording: Recording) -> None:
        stream = self._stream
        assert stream is not None
        dt = recording.config["simulation.tick_s"]
        for index, face in wall_faces(recording).items():
            if self._faces.get(index) == face:
                continue
            entity = f"{FACE_ENTITY}/{index}"
            if index not in self._faces:
                stream.log(entity, rr.SeriesLines(names=["wall face"], colors=[[110, 110, 110]], widths=[2.0]),
                           static=True)
            first, last, angle = face
            ticks = np.array([first, last])
            stream.send_columns(entity, indexes=[rr.TimeColumn("tick", sequence=ticks),
                                                 rr.TimeColumn("time", duration=ticks * dt)],
                                columns=rr.Scalars.columns(scalars=[angle, angle]))
            self._faces[index] = face

    # -- running --------------------------------------------------------------------------------

    def describe(self, run: bool = False) -> str:
        """What a person sees on opening the page, in one line; ``run``: the file is the one a
        run under way writes."""
        rec = self.recording
        assert rec is not None
        n = len(rec.events)
        head = f"{self.path}: {rec.run['scene']}, {rec.ticks} ticks, {n} contact event{'s' * (n != 1)}"
        if self.ticks is not None:
            head += f"; opens on event {self.event}, ticks {self.ticks[0]} to {self.ticks[1]} selected"
        if run and not self.complete:
            head += "; each block of the run shown as it is flushed"
        elif self.live:
            head += ("; still being written (or its writer was killed): what is flushed so far, "
                     "and each block as it is flushed")
        return head + "; Ctrl-C stops serving"

    def follow(self, running: Callable[[], bool], report: Callable[[str], Any] | None = None) -> None:
        """Serve until ``running()`` is false, sending a file still being written block by block;
        ``report`` is given one line when such a file is complete."""
        step = 0.1
        waited = 0.0
        while running():
            if waited >= POLL_S:
                waited = 0.0
                was_complete = self.complete
                self.update()
                if self.complete and not was_complete and report is not None and self.recording is not None:
                    n = len(self.recording.events)
                    report(f"{self.path} is complete: {self.recording.ticks} ticks, "
                           f"{n} contact event{'s' * (n != 1)}")
            time.sleep(step)
            waited += step

    def close(self) -> None:
        """Stop the data server and drop the temporary copy; the page's server stops with the process."""
        if self._stream is not None:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                self._stream.disconnect()
            self._stream = None
        shutil.rmtree(self._folder, ignore_errors=True)

