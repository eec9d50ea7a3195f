"""Hostile inputs and failing peers at the command line: one line and a documented status, never a
traceback, never a hang, nothing the user owns replaced."""

from __future__ import annotations

import os
import resource
import signal
import stat
import subprocess
import sys
import threading
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest

from estimation import ConfigError, EncoderWindowParams, FoawParams, LeastSquaresParams, make_estimator
from estimation.base import EstimatorSetup
from haptics.cli.main import main
from haptics.device.config import SimulationParams
from haptics.device.sensors import AnalogSensorParams
from haptics.loop.guard import tick_count
from haptics.record.recorder import RecordingParams, sidecar_path
from haptics.record.replay import ReplayError, read_recording
from haptics.scenarios.catalog import scenario


def _haptics(*args: str, **kwargs) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "haptics", *args], capture_output=True, text=True, timeout=120,
                          **kwargs)


@pytest.mark.parametrize(("target", "expected"), [
    ("/dev/full", "expected a regular file"), ("/tmp", "expected a regular file"), ("", "expected a file name"),
    ("/nonexistent-directory/run.rrd", "expected a file in an existing directory")])
def test_a_record_path_that_is_not_a_writable_file_is_refused_before_the_run(target, expected):
    proc = _haptics("run", "wall", "--duration", "0.1", "--record", target)
    assert proc.returncode == 2 and "Traceback" not in proc.stderr
    assert proc.stderr.strip().splitlines()[-1].startswith("haptics: error: record = ")
    assert expected in proc.stderr


def test_a_recording_that_fails_during_the_run_is_said_first_and_exits_3(tmp_path):
    """A file size limit stops the writer at 600 kB (a block is about 280 kB): the run goes on to
    its end, its summary's first line says the recording was lost, the status is 3, and the file
    replays up to its last complete block."""
    path = tmp_path / "run.rrd"

    def limited() -> None:
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
        resource.setrlimit(resource.RLIMIT_FSIZE, (600_000, 600_000))

    proc = _haptics("run", "wall", "--record", str(path), preexec_fn=limited)
    assert proc.returncode == 3, proc.stderr
    first = proc.stdout.splitlines()[0]
    assert first.startswith("LOST: the recording failed during the run")
    assert "wall: 4 s, 4000 ticks" in proc.stdout  # the run itself went to its end
    rec = read_recording(path)
    assert 0 < rec.ticks < 4000


def test_ctrl_c_in_an_experiment_is_one_line_and_status_130(tmp_path):
    proc = subprocess.Popen([sys.executable, "-m", "haptics", "velocity-experiment", "--out", str(tmp_path)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    time.sleep(3.0)  # into its runs
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130
    assert "Traceback" not in err and err.strip().splitlines()[-1] == "haptics: interrupted"


def test_the_config_file_is_never_the_recording(tmp_path: Path):
    config = tmp_path / "device.toml"
    config.write_text('preset = "re40"\n')
    proc = _haptics("run", "wall", "--duration", "0.1", "--config", str(config), "--record", str(config))
    assert proc.returncode == 2 and "Traceback" not in proc.stderr
    assert "record = " in proc.stderr and "other than the configuration file" in proc.stderr
    assert config.read_text() == 'preset = "re40"\n'


@pytest.mark.parametrize(("make", "message"), [
    (lambda: AnalogSensorParams(oversampling=10**9), r"oversampling = 1000000000: expected an integer from 1 to 1024"),
    (lambda: SimulationParams(physics_step_s=1e-9), r"physics_step_s = 1e-09: expected at least tick_s / 1000"),
    (lambda: SimulationParams(tick_s=1e-9), r"tick_s = 1e-09: expected at least 1e-05 s"),
    (lambda: FoawParams(window_max=10**8), r"window_max = 100000000: expected an integer from 1 to 256"),
    (lambda: LeastSquaresParams(window=10**8), r"window = 100000000: expected an integer from"),
    (lambda: tick_count(1e6, 1e-3), r"duration = 1000000.0: expected at most 3600 s at a 0.001 s tick"),
])
def test_an_input_that_sizes_memory_or_time_is_bounded_before_anything_is_allocated(make, message):
    """Each was accepted before and grew until the machine's memory ran out (oversampling 1e9:
    24 GB), ended in MemoryError (windows, durations) or crawled (a 1 ns physics step: 47 ticks in
    120 s); now each is one error naming the field, its value and the limit."""
    with pytest.raises(ConfigError, match=message):
        make()


def test_a_window_in_seconds_is_bounded_in_ticks():
    with pytest.raises(ConfigError, match=r"window_s = 1000.0: expected at most 10000 ticks"):
        make_estimator("encoder-window", EstimatorSetup(), EncoderWindowParams(window_s=1000.0))


@pytest.mark.parametrize(("text", "message"), [
    (b"\xff\xfe\x00binary", "expected a TOML file, which is UTF-8 text"),
    (b"a = " + b"[" * 2000 + b"]" * 2000 + b"\n", "expected a TOML file nested less deeply"),
    (b"[motor]\nresistance_ohm = 1e308\ninductance_H = 0.24e-3\ntorque_constant_NmA = 23.4e-3\n"
     b"rotor_inertia_kgm2 = 10.3e-7\nviscous_friction_Nms = 2e-7\ncoulomb_friction_Nm = 0.5e-3\n",
     "motor.resistance_ohm = 1e+308: expected a value from 0.0001 to 10000"),
])
def test_a_configuration_file_that_would_have_been_a_traceback_is_one_line(tmp_path, text, message):
    path = tmp_path / "device.toml"
    path.write_bytes(text)
    proc = _haptics("run", "wall", "--duration", "0.1", "--config", str(path))
    assert proc.returncode == 2 and "Traceback" not in proc.stderr, proc.stderr
    assert message in proc.stderr


def test_emulate_never_replaces_a_file_at_its_link_path(tmp_path):
    precious = tmp_path / "notes.txt"
    precious.write_text("mine")
    for target in (precious, tmp_path):
        proc = _haptics("emulate", "wall", "--link", str(target))
        assert proc.returncode == 2 and "Traceback" not in proc.stderr
        assert "expected a free path or a symbolic link" in proc.stderr
    assert precious.read_text() == "mine"


def test_replay_of_a_directory_says_what_it_is(tmp_path):
    proc = _haptics("replay", str(tmp_path))
    assert proc.returncode == 2 and "not a recording file" in proc.stderr


def within(seconds: float, call: Callable[..., Any], *args: Any) -> Any:
    """``call(*args)`` in a thread of its own, which must end within ``seconds``: a call blocked
    on a pipe fails the test instead of hanging it. Its result, or its exception raised."""
    outcome: dict[str, Any] = {}

    def run() -> None:
        try:
            outcome["result"] = call(*args)
        except BaseException as error:  # raised in the test's thread
            outcome["error"] = error

    thread = threading.Thread(target=run, daemon=True)
    thread.start()
    thread.join(seconds)
    assert not thread.is_alive(), f"{getattr(call, '__name__', call)} still blocked after {seconds} s"
    if "error" in outcome:
        raise outcome["error"]
    return outcome["result"]


def record(path: Path, duration_s: float = 0.3) -> Any:
    """The wall recorded to ``path`` in blocks of 100 ticks."""
    return scenario("wall").loop(recording=RecordingParams(path=path, flush_interval_s=0.1)).run(duration_s)


def is_pipe(path: Path) -> bool:
    return stat.S_ISFIFO(os.lstat(path).st_mode)


#: A run that holds its recording's file: its recorder made (the file locked, truncated and its
#: properties flushed to it), it waits for a line on stdin, then runs 0.3 s.
HOLDS_THE_FILE = """
import sys
from haptics.record.recorder import RecordingParams
from haptics.scenarios.catalog import scenario
loop = scenario("wall").loop(recording=RecordingParams(path=sys.argv[1], flush_interval_s=0.1))
loop.recorder.rec.flush()
print("writing", flush=True)
sys.stdin.readline()
loop.run(0.3)
"""


def test_a_second_run_to_a_file_being_written_is_refused_before_it_touches_it(tmp_path, capsys):
    """Two runs to one file both exited 0 and left a file that did not replay; the second is now
    refused in one line (exit 2), the first goes on and its file replays."""
    path = tmp_path / "run.rrd"
    first = subprocess.Popen([sys.executable, "-c", HOLDS_THE_FILE, str(path)], stdin=subprocess.PIPE,
                             stdout=subprocess.PIPE, text=True)
    try:
        assert first.stdout.readline() == "writing\n"
        before = path.read_bytes(), path.stat().st_mtime_ns
        assert main(["run", "wall", "--duration", "0.1", "--record", str(path)]) == 2
        assert capsys.readouterr().err == (f"haptics: error: record = '{path}': expected a file no other run is "
                                           "writing (another run is recording to it: its file is locked)\n")
        assert (path.read_bytes(), path.stat().st_mtime_ns) == before
        first.communicate("go\n", timeout=60)
    finally:
        if first.poll() is None:
            first.kill()
            first.wait()
    assert first.returncode == 0
    assert read_recording(path).ticks == 300
    record(path, 0.2)  # the lock goes with the run that held it
    assert read_recording(path).ticks == 200


def test_a_pipe_where_a_file_is_meant_is_refused_in_one_line(tmp_path, capsys):
    """As the recording, the file replayed or exported, and the export's output (which blocked)."""
    recording = tmp_path / "wall.rrd"
    record(recording)
    for name in ("pipe.rrd", "pipe.csv"):
        os.mkfifo(tmp_path / name)
    pipe = tmp_path / "pipe.rrd"
    for argv, said in (
            (["run", "wall", "--duration", "0.1", "--record", str(pipe)],
             f"record = '{pipe}': expected a regular file"),
            (["replay", str(pipe)], f"{pipe}: not a recording file"),
            (["export", str(pipe), "--to", str(tmp_path / "out.csv")], f"{pipe}: not a recording file"),
            (["export", str(recording), "--to", str(tmp_path / "pipe.csv")],
             f"{tmp_path / 'pipe.csv'}: cannot write it (not a regular file")):
        assert within(30, main, argv) == 2
        err = capsys.readouterr().err
        assert err.startswith(f"haptics: error: {said}") and err.count("\n") == 1, err
    assert is_pipe(pipe) and is_pipe(tmp_path / "pipe.csv")
    assert sorted(os.listdir(tmp_path)) == ["pipe.csv", "pipe.rrd", "wall.rrd"]


def test_a_pipe_at_the_sidecar_is_never_replaced_nor_opened(tmp_path):
    """Recording: refused before the file is touched (the sidecar was renamed over the pipe).
    Replaying a torn file: the pipe is not read (the replay blocked on it)."""
    path = tmp_path / "run.rrd"
    path.write_bytes(b"mine")
    os.mkfifo(sidecar_path(path))
    with pytest.raises(ConfigError, match=r"record = .*run.rrd': expected a file whose sidecar run.rrd.flushed is "
                                          r"absent or a regular file"):
        scenario("wall").loop(recording=RecordingParams(path=path))
    assert path.read_bytes() == b"mine" and is_pipe(sidecar_path(path))
    whole = tmp_path / "whole.rrd"
    record(whole)
    path.write_bytes(whole.read_bytes()[:100_000])  # torn
    with pytest.raises(ReplayError, match="not a readable Rerun recording"):
        within(30, read_recording, path)
    assert is_pipe(sidecar_path(path))


def test_the_sidecars_temporary_never_collides_with_a_file_there(tmp_path):
    """Its name is its own (it was ``FILE.rrd.flushed.tmp``, and a pipe there blocked the run)."""
    path = tmp_path / "run.rrd"
    taken = tmp_path / "run.rrd.flushed.tmp"
    os.mkfifo(taken)
    result = within(60, record, path)
    assert result.recording_error == "" and read_recording(path).ticks == 300
    assert is_pipe(taken) and sorted(os.listdir(tmp_path)) == ["run.rrd", "run.rrd.flushed.tmp"]


def test_a_sidecar_that_cannot_be_written_leaves_no_temporary_and_releases_the_file(tmp_path):
    """A directory put at the sidecar's path once the run has started: the rename over it fails,
    the recording stops (the run goes on), its temporary is removed and its file unlocked."""
    path = tmp_path / "run.rrd"
    loop = scenario("wall").loop(recording=RecordingParams(path=path, flush_interval_s=0.1))
    sidecar_path(path).mkdir()
    result = loop.run(0.3)
    assert result.ticks == 300 and result.recording_error.startswith("IsADirectoryError")
    assert sorted(os.listdir(tmp_path)) == ["run.rrd", "run.rrd.flushed"]
    sidecar_path(path).rmdir()
    record(path, 0.2)  # in the same process: the failed recorder holds no lock
    assert read_recording(path).ticks == 200


#: A file name past the file system's NAME_MAX (255 bytes on Linux): stat raises ENAMETOOLONG.
LONG = "x" * 300


@pytest.mark.parametrize("args", [
    ["replay", LONG], ["export", LONG, "--to", "out.csv"], ["export", "{rrd}", "--to", LONG + ".csv"],
    ["run", "wall", "--duration", "0.01", "--record", LONG], ["emulate", "wall", "--link", LONG],
], ids=["replay", "export-file", "export-to", "run-record", "emulate-link"])
def test_a_name_too_long_for_the_file_system_is_one_line(args, tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    rrd = tmp_path / "w.rrd"
    if "{rrd}" in args:
        assert main(["run", "wall", "--duration", "0.05", "--record", str(rrd)]) == 0
        capsys.readouterr()
    code = main([str(rrd) if a == "{rrd}" else a for a in args])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and err[0].startswith("haptics: error: ") and "File name too long" in err[0]
