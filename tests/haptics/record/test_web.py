"""``haptics replay FILE --web`` as a person sees it: a short wall run served to Rerun's web
viewer, loaded in headless Chromium (WebGL through SwiftShader), looked at, screenshot and
checked: the viewer started (not its loading or error screen), the recording in it to its last
tick, the blueprint's panels there by name, the plots not blank. The check fails on an empty
recording; files that are not recordings and a port in use are refused on one line.

The viewer draws on a canvas, so its panel names are not in the page's DOM: they are read from
the viewer's own state (``WebHandle.viewer_state()``, the protobuf the Rerun web viewer's
``getState`` reads), and the plots are checked by their pixels.

HAPTICS_WEB_SCREENSHOT=PATH also writes the contact event's screenshot to PATH (the how-to's
``docs/how-to/web-replay.png``).
"""

from __future__ import annotations

import io
import os
import selectors
import shutil
import signal
import socket
import subprocess
import sys
import textwrap
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

import numpy as np
import pytest

from haptics.record.layouts import VIEWS
from haptics.record.recorder import RecordingParams, sidecar_path
from haptics.scenarios.catalog import scenario

CHROMIUM = shutil.which("chromium")
needs_chromium = pytest.mark.skipif(CHROMIUM is None, reason="no Chromium here (apt-get install -y chromium): "
                                                             "the web viewer is looked at in a browser")
#: Headless Chromium with WebGL on the CPU (SwiftShader), nothing fetched from the network.
FLAGS = ["--headless=new", "--no-sandbox", "--use-angle=swiftshader", "--enable-unsafe-swiftshader",
         "--disable-background-networking", "--disable-component-update", "--disable-sync", "--no-first-run",
         "--disable-quic"]
WIDTH, HEIGHT = 1280, 800
TICKS = 1500  # the 1.5 s wall run: one contact, ticks 611 to 1384


def free_ports() -> int:
    """A port P with P + 1 free too, on every interface (as the web viewer's servers bind)."""
    for _ in range(100):
        with socket.socket() as a:
            a.bind(("0.0.0.0", 0))
            port = a.getsockname()[1]
            if port < 65535:
                with socket.socket() as b:
                    try:
                        b.bind(("0.0.0.0", port + 1))
                    except OSError:
                        continue
                    return port
    raise RuntimeError("no two free ports in a row")


@pytest.fixture(scope="module")
def wall(tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("web") / "wall.rrd"
    scenario("wall").loop(None, seed=0, recording=RecordingParams(path=path)).run(1.5)
    return path


@contextmanager
def serving(*command: str, timeout: float = 30) -> Iterator[str]:
    """Run ``command`` (a server that prints ``web viewer: URL``), yield the URL; then Ctrl-C it:
    it must end with status 0 and no traceback."""
    proc = subprocess.Popen(list(command), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        url = _url_line(proc, timeout)
        yield url
        proc.send_signal(signal.SIGINT)
        _, err = proc.communicate(timeout=30)
        assert proc.returncode == 0, err
        assert "Traceback" not in err and "ERROR" not in err, err
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()


def _url_line(proc: subprocess.Popen, timeout: float) -> str:
    with selectors.DefaultSelector() as sel:
        sel.register(proc.stdout, selectors.EVENT_READ)
        if not sel.select(timeout):
            raise AssertionError(f"no URL printed in {timeout} s")
    line = proc.stdout.readline()
    assert line.startswith("web viewer: http://127.0.0.1:"), (line, proc.stderr.read() if proc.poll() else "")
    return line.split(": ", 1)[1].strip()


@pytest.fixture(scope="module")
def browser():
    sync_api = pytest.importorskip("playwright.sync_api", reason="playwright is in the dev extra")
    with sync_api.sync_playwright() as p:
        chromium = p.chromium.launch(executable_path=CHROMIUM, args=FLAGS)
        yield chromium
        chromium.close()


# -- the viewer's state ---------------------------------------------------------------------------

def _varint(data: bytes, i: int) -> tuple[int, int]:
    value = shift = 0
    while True:
        byte = data[i]
        i += 1
        value |= (byte & 0x7F) << shift
        shift += 7
        if byte < 0x80:
            return value, i


def _fields(data: bytes) -> list[tuple[int, int | bytes]]:
    """A protobuf message's fields, in order: numbers and values (bytes for the length-delimited)."""
    out: list[tuple[int, int | bytes]] = []
    i = 0
    while i < len(data):
        key, i = _varint(data, i)
        number, wire = key >> 3, key & 7
        if wire == 0:
            value, i = _varint(data, i)
        elif wire == 2:
            n, i = _varint(data, i)
            value, i = data[i:i + n], i + n
        elif wire in (1, 5):
            n = 8 if wire == 1 else 4
            value, i = data[i:i + n], i + n
        else:
            raise ValueError(f"wire type {wire}")
        out.append((number, value))
    return out


def _field(data: bytes, number: int, default=None):
    return next((v for n, v in _fields(data) if n == number), default)


def viewer_state(page) -> dict:
    """What the viewer shows: its location (the open recording's ``about:recording?...``), its
    views (kind, name, origin), and its timelines with each one's last time."""
    data = bytes(page.evaluate("(async () => Array.from(await window._handle.viewer_state()))()"))
    views, timelines = [], {}
    for number, value in _fields(data):
        if number == 5:  # a view: 2 its kind, 3 its name, 4 its origin
            views.append(tuple(_field(value, k, b"").decode() for k in (2, 3, 4)))
        elif number == 3:  # an open recording: 2 its timelines, each 1 its name, 3 its range
            for n, timeline in _fields(value):
                if n == 2:
                    name = _field(_field(timeline, 1, b""), 1, b"").decode()
                    timelines[name] = _field(_field(timeline, 3, b""), 2, 0)
    return {"location": _field(data, 1, b"").decode(), "views": views, "timelines": timelines}


# -- the check --------------------------------------------------------------------------------------

#: The rotary blueprint, as a person sees it: the plots' column (3/5 of the width, rows 1:1:1.3:1
#: between the top bar and the time bar), the events, device and state column beside it.
TOP_BAR, TIME_BAR, PLOT_ROWS = 36, 30, (1.0, 1.0, 1.3, 1.0)


def plot_regions(width: int = WIDTH, height: int = HEIGHT) -> dict[str, tuple[int, int, int, int]]:
    """Where each of the left column's plots draws its data (x0, y0, x1, y1): inside the view, below
    its title, above its time axis, left of its legend."""
    column = width * 3 // 5
    y, usable = TOP_BAR, height - TOP_BAR - TIME_BAR
    regions = {}
    for name, share in zip(list(VIEWS)[:4], PLOT_ROWS, strict=True):
        h = usable * share / sum(PLOT_ROWS)
        regions[name] = (20, int(y + 30), column - 180, int(y + h - 22))
        y += h
    return regions


def coloured_pixels(image: np.ndarray) -> np.ndarray:
    """The pixels of a line, a marker: saturated, unlike the plots' background, grid and labels."""
    rgb = image[..., :3].astype(int)
    return (rgb.max(axis=-1) - rgb.min(axis=-1)) > 80


def look(page, url: str | None, *, last_tick: int, shot: Path, timeout: float = 40.0) -> np.ndarray:
    """Open ``url`` (``None``: the page is open already), wait for the viewer to start (its page
    loaded, its WebAssembly running), then up to ``timeout`` s for it to show the recording to
    ``last_tick``, and for it to settle; screenshot it to ``shot`` and check it; the screenshot
    (RGB). Fails, saying what it saw, on the loading screen, the error screen, a viewer that
    shows no recording, or not all of it, a panel missing, a blank plot."""
    from PIL import Image

    if url is not None:
        page.goto(url)
    deadline = time.monotonic() + 30  # to start: the page's 43 MB of WebAssembly, compiled
    seen, started = "nothing", False
    while True:
        center = page.evaluate("(document.getElementById('center_text') || {}).innerText || ''").strip()
        if "error occurred" in center or "crashed" in center:
            raise AssertionError(f"the viewer shows its error screen: {' '.join(center.split())[:300]}")
        if not started and page.evaluate("typeof window._handle !== 'undefined' && "
                                         "document.getElementById('the_canvas_id').classList.contains('visible')"):
            started, deadline = True, time.monotonic() + timeout
        if started:
            if page.evaluate("window._handle.has_panicked()"):
                raise AssertionError(f"the viewer panicked: {page.evaluate('window._handle.panic_message()')}")
            state = viewer_state(page)
            reached = state["timelines"].get("tick")
            if not state["location"].startswith("about:recording"):
                seen = f"no recording open in the viewer (at {state['location'] or 'its start page'})"
            elif reached is None:
                seen = "no data on the tick timeline: an empty recording"
            elif reached < last_tick:
                seen = f"the tick timeline reaches tick {reached} of {last_tick}"
            else:
                break
        else:
            seen = f"its loading screen ({' '.join(center.split()) or 'blank'})"
        if time.monotonic() > deadline:
            raise AssertionError(f"the viewer shows {seen}" + (f", {timeout:.0f} s after it started" if started else
                                                                ", not started after 30 s"))
        time.sleep(0.5)
    names = {name for _, name, _ in state["views"]}
    missing = [name for name in VIEWS if name not in names]
    assert not missing, f"panels missing from the viewer: {missing} (it has {sorted(names)})"
    # settled: two screenshots in a row alike (the plots drawn, the data all in)
    before = None
    for _ in range(12):
        png = page.screenshot()
        if png == before:
            break
        before = png
        time.sleep(0.5)
    shot.write_bytes(png)
    image = np.asarray(Image.open(io.BytesIO(png)).convert("RGB"))
    assert len(np.unique(image.reshape(-1, 3), axis=0)) > 1000, "a screen of few colours: not the viewer's plots"
    for name, (x0, y0, x1, y1) in plot_regions(image.shape[1], image.shape[0]).items():
        region = coloured_pixels(image[y0:y1, x0:x1])
        assert region.sum() >= 400, f"the plot '{name}' is blank: {region.sum()} coloured pixels"
    return image


# -- the tests ----------------------------------------------------------------------------------------

@needs_chromium
def test_a_contact_event_in_the_web_viewer(wall, browser, tmp_path):
    port = free_ports()
    page = browser.new_page(viewport={"width": WIDTH, "height": HEIGHT})
    shot = tmp_path / "web-replay.png"
    with serving(sys.executable, "-m", "haptics", "replay", str(wall), "--web", "--port", str(port),
                 "--event", "0") as url:
        assert url == (f"http://127.0.0.1:{port}/?url=rerun%2Bhttp%3A%2F%2F127.0.0.1%3A{port + 1}%2Fproxy")
        image = look(page, url, last_tick=TICKS - 1, shot=shot)
        state = viewer_state(page)
    page.close()
    # the blueprint's views, each of its kind on its entity
    assert {(kind, origin) for kind, _, origin in state["views"]} >= {
        ("TimeSeries", "/signals/position"), ("TimeSeries", "/signals/torque"), ("TimeSeries", "/signals/speed"),
        ("TimeSeries", "/signals/energy"), ("TextLog", "/events"), ("3D", "/")}
    # the wall face, a straight grey line across the angle plot
    x0, y0, x1, y1 = plot_regions()["angle (rad) and the wall face"]
    grey = np.all(np.abs(image[y0:y1, x0:x1].astype(int) - 110) < 25, axis=-1)
    assert grey.sum(axis=1).max() > (x1 - x0) // 2, "no wall face across the angle plot"
    if os.environ.get("HAPTICS_WEB_SCREENSHOT"):
        shutil.copyfile(shot, os.environ["HAPTICS_WEB_SCREENSHOT"])


EMPTY = textwrap.dedent("""
    import sys, time
    from urllib.parse import quote
    import rerun as rr
    from haptics.record.layouts import blueprint
    port = int(sys.argv[1])
    rec = rr.RecordingStream("haptics")
    data = rec.serve_grpc(grpc_port=port + 1)
    rec.send_blueprint(blueprint((0, 100)))  # the haptics layout, and not one signal
    rr.serve_web_viewer(web_port=port, open_browser=False, connect_to=data)
    print(f"web viewer: http://127.0.0.1:{port}/?url={quote(data, safe='')}", flush=True)
    try:
        while True:
            time.sleep(0.2)
    except KeyboardInterrupt:
        pass
""")


@needs_chromium
def test_the_check_fails_on_an_empty_recording_and_on_data_out_of_reach(browser, tmp_path):
    """What `haptics replay` never serves (it refuses a recording without samples), served
    straight from Rerun: the haptics blueprint, no signal; and the viewer's page with its data's
    server gone. The check says so."""
    port, gone = free_ports(), free_ports()
    with serving(sys.executable, "-c", EMPTY, str(port)) as url:
        pages = []
        for shown in (url, url.replace(f"%3A{port + 1}%2F", f"%3A{gone}%2F")):  # both at once
            pages.append(browser.new_page(viewport={"width": WIDTH, "height": HEIGHT}))
            pages[-1].goto(shown)
        failures = []
        for page in pages:
            with pytest.raises(AssertionError) as failed:
                look(page, None, last_tick=TICKS - 1, shot=tmp_path / "empty.png", timeout=3)
            page.close()
            failures.append(str(failed.value))
    print("the check on an empty recording:", failures[0])
    print("the check on data out of reach:", failures[1])
    assert failures[0] == "the viewer shows no data on the tick timeline: an empty recording, 3 s after it started"
    assert failures[1].startswith("the viewer shows no recording open in the viewer")


def replay(capsys, *args: str) -> tuple[int, str, str]:
    """``haptics ARGS`` in this process: its status, stdout and stderr. (What is refused is refused
    before anything is served.)"""
    from haptics.cli.main import main

    code = main(list(args))
    out, err = capsys.readouterr()
    return code, out, "\n".join(line for line in err.splitlines() if "warning" not in line) + "\n"


def test_files_that_are_not_recordings_are_refused_as_replay_refuses_them(wall, tmp_path, capsys):
    """A corrupt, a torn (no sidecar), a foreign and an empty file: the one-line error of
    `haptics replay`, exit 2, and nothing served."""
    import rerun as rr

    bad = tmp_path / "bad.rrd"
    bad.write_bytes(b"not a rerun file at all" * 20)
    torn = tmp_path / "torn.rrd"
    torn.write_bytes(wall.read_bytes()[:200_000])
    foreign = tmp_path / "other.rrd"
    rec = rr.RecordingStream("someone-else")
    rec.save(str(foreign))
    rec.log("x", rr.Scalars(1.0))
    rec.disconnect()
    empty = tmp_path / "empty.rrd"
    rec = rr.RecordingStream("haptics")
    rec.save(str(empty))
    rec.disconnect()
    port = free_ports()
    for path, why in ((bad, "not a readable Rerun recording"),
                      (torn, "not a readable Rerun recording ("),
                      (foreign, "not a haptics recording (application someone-else)"),
                      (empty, "not a haptics run recording (no configuration or samples in it)")):
        code, _, plain = replay(capsys, "replay", str(path))
        web_code, web_out, web_err = replay(capsys, "replay", str(path), "--web", "--port", str(port), "--event", "0")
        assert code == web_code == 2 and web_err == plain, (path, plain, web_err)
        assert plain.startswith(f"haptics: error: {path}: {why}") and plain.count("\n") == 1
        assert web_out == ""  # no URL: nothing served
    with socket.socket() as probe:  # and nothing listens
        probe.bind(("0.0.0.0", port + 1))


def test_a_port_in_use_is_named_on_one_line(wall, capsys):
    port = free_ports()
    with socket.socket() as taken:
        taken.bind(("127.0.0.1", port + 1))
        taken.listen()
        for args in (("replay", str(wall)), ("run", "wall", "--duration", "0.1")):
            code, out, err = replay(capsys, *args, "--web", "--port", str(port))
            assert code == 2 and out == ""
            assert err == (f"haptics: error: port {port + 1} (the recording's data, --port + 1) is in use: "
                           "choose another with --port\n")


def test_sigterm_stops_serving_cleanly(wall):
    port = free_ports()
    proc = subprocess.Popen([sys.executable, "-m", "haptics", "replay", str(wall), "--web", "--port", str(port)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    _url_line(proc, 30)
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=30)
    assert proc.returncode == 0 and "Traceback" not in err
    assert err.startswith(f"{wall}: wall, 1500 ticks, 1 contact event; Ctrl-C stops serving")


def test_a_recording_still_being_written_is_followed_block_by_block(tmp_path):
    """The file of a run under way (its sidecar names its flushed blocks): what is flushed is sent
    at once, each block after it as it is flushed, the wall face when its contact ends."""
    from haptics.record.web import WebReplay, wall_faces

    path = tmp_path / "live.rrd"
    proc = subprocess.Popen([sys.executable, "-m", "haptics", "run", "wall", "--realtime", "--rt-best-effort",
                             "--duration", "30", "--record", str(path)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        deadline = time.monotonic() + 30
        while not sidecar_path(path).exists():
            assert time.monotonic() < deadline, "no block flushed"
            time.sleep(0.05)
        web = WebReplay(path, free_ports())
        try:
            web.open()
            assert web.live and not web.complete
            first = web.recording.ticks
            assert first >= 1000 and "still being written" in web.describe()
            deadline = time.monotonic() + 20
            while web.recording.ticks < first + 1000:
                assert time.monotonic() < deadline, "no block followed"
                web.update()
                time.sleep(0.1)
            proc.send_signal(signal.SIGINT)
            proc.communicate(timeout=60)
            while not web.complete:
                assert time.monotonic() < deadline + 30, "never complete"
                web.update()
                time.sleep(0.1)
            assert not web.live and web.recording.ticks > first + 1000
            # each finished contact's wall face, from the recording: the wall scene's is at 0.3 rad
            faces = wall_faces(web.recording)
            assert faces and all(abs(angle - 0.3) < 1e-9 for _, _, angle in faces.values())
        finally:
            web.close()
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()


def test_a_run_streams_to_the_web_viewer_while_it_records(tmp_path):
    """haptics run --web: the URL and the viewer's lines on stderr, the summary alone on stdout;
    after the run the viewer goes on until Ctrl-C, then exit 0."""
    import json

    port = free_ports()
    path = tmp_path / "run.rrd"
    proc = subprocess.Popen([sys.executable, "-m", "haptics", "run", "wall", "--duration", "1.5", "--record", str(path),
                             "--web", "--port", str(port), "--json"], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True)
    try:
        lines = []
        deadline = time.monotonic() + 60
        over = "haptics: the run is over; the web viewer still shows it: Ctrl-C to stop\n"
        while not (over in lines and any(line.endswith("Ctrl-C stops serving\n") for line in lines)):
            assert time.monotonic() < deadline and proc.poll() is None, lines
            lines.append(proc.stderr.readline())
        assert lines[0] == (f"web viewer: http://127.0.0.1:{port}/"
                            f"?url=rerun%2Bhttp%3A%2F%2F127.0.0.1%3A{port + 1}%2Fproxy\n")
        proc.send_signal(signal.SIGINT)
        out, err = proc.communicate(timeout=30)
        assert proc.returncode == 0 and "Traceback" not in err
        assert json.loads(out)["ticks"] == TICKS
        assert not sidecar_path(path).exists()
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
