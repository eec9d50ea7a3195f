"""A fork server for the command line's property tests (``test_properties.py``).

Starting ``python -m haptics`` costs about a second of imports before a command does anything,
far more than a short command's own work; a few hundred cases would cost minutes. So one fresh
interpreter (:class:`ForkServer`, this file run as a script) imports the command line once, runs a
few short commands to load what they import lazily (MuJoCo, SciPy, matplotlib), checks that it
has no thread but its main one (a thread holding a lock at :func:`os.fork` would leave that lock
held in the child: Rerun starts threads when imported, so nothing imports it here), and then forks
one child per case, each forked while the case before it runs (a fork costs about 8 ms, and so
does the exit, which no case waits for). The child is the command as a user starts it, minus the
imports:

- in a process group of its own (SIGINT goes to the group, as a terminal's Ctrl-C does, pool
  workers included; a case over its time is killed with its whole group); a case's SIGINT is
  timed from the moment the child calls ``main`` (it says so on a pipe), not from the fork;
- its address space limited (``RLIMIT_AS``) and its files' size limited (``RLIMIT_FSIZE``, which
  also bounds what it may print);
- stdin from ``/dev/null``, stdout and stderr to files, read back by the server;
- ``haptics.cli.main.main(argv)`` and its status, as ``python -m haptics`` exits with it: an
  uncaught exception prints its traceback and exits with 1, an output that cannot be flushed at
  exit with 120, as the interpreter does; a child killed by signal N ends with 128 + N.

The server reads one JSON request a line on stdin and answers one JSON line on stdout.
"""

from __future__ import annotations

import contextlib
import gc
import json
import math
import os
import select
import signal
import subprocess
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

__all__ = ["ForkServer", "Outcome"]

#: Most bytes of a case's stdout and of its stderr read back.
_KEEP = 1 << 20

#: The environment of the server (and so of every case): one BLAS thread (the server must be
#: single-threaded to fork), no progress bars, a UTF-8 locale as a user's terminal has.
_ENV = {"OPENBLAS_NUM_THREADS": "1", "OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1", "TQDM_DISABLE": "1",
        "LC_ALL": "C.UTF-8", "MPLBACKEND": "Agg"}


@dataclass(frozen=True)
class Outcome:
    """How one case ended.

    Attributes
    ----------
    status : int
        Its exit status; 128 + N if signal N ended it (a case killed at its time limit: 137).
    stdout, stderr : str
        What it printed (the first MiB of each, decoded with replacement).
    elapsed_s : float
        Wall-clock time from its fork to its end, s.
    max_rss_bytes : int
        Its peak resident memory, bytes (its own: a pool worker has its own limits).
    timed_out : bool
        Whether it was killed at its time limit.
    """

    status: int
    stdout: str
    stderr: str
    elapsed_s: float
    max_rss_bytes: int
    timed_out: bool


class ForkServer:
    """The server process and its pipe (module docstring).

    Parameters
    ----------
    memory_bytes : int
        Each case's address-space limit, bytes.
    file_size_bytes : int
        Each case's file size limit (its outputs and stdout and stderr), bytes.
    start_timeout_s : float
        How long the server may take to import and warm up, s.
    """

    def __init__(self, *, memory_bytes: int, file_size_bytes: int, start_timeout_s: float = 120.0) -> None:
        self.memory_bytes = memory_bytes
        self.file_size_bytes = file_size_bytes
        env = {**os.environ, **_ENV}
        env.pop("PYTHONUNBUFFERED", None)
        self._proc = subprocess.Popen([sys.executable, str(Path(__file__).resolve())], stdin=subprocess.PIPE,
                                      stdout=subprocess.PIPE, stderr=subprocess.PIPE, env=env, text=True)
        ready = self._reply(start_timeout_s)
        if ready.get("ready") is not True:
            raise RuntimeError(f"the fork server did not start: {ready}")

    def run(self, argv: list[str], *, cwd: Path, timeout_s: float, interrupt_after_s: float | None = None,
            file_size_bytes: int | None = None) -> Outcome:
        """Run ``haptics ARGV`` in a forked child in ``cwd``; killed after ``timeout_s``, sent SIGINT
        after ``interrupt_after_s`` if given, its files limited to ``file_size_bytes`` if given
        (default the server's)."""
        request = {"argv": argv, "cwd": str(cwd), "timeout_s": timeout_s, "interrupt_after_s": interrupt_after_s,
                   "memory_bytes": self.memory_bytes, "file_size_bytes": file_size_bytes or self.file_size_bytes}
        assert self._proc.stdin is not None
        self._proc.stdin.write(json.dumps(request) + "\n")
        self._proc.stdin.flush()
        answer = self._reply(timeout_s + 30.0)
        return Outcome(**answer)

    def _reply(self, timeout_s: float) -> dict[str, Any]:
        assert self._proc.stdout is not None
        readable, _, _ = select.select([self._proc.stdout], [], [], timeout_s)
        line = self._proc.stdout.readline() if readable else ""
        if not line:
            self._proc.kill()
            _, err = self._proc.communicate()
            raise RuntimeError(f"the fork server stopped answering: {err[-2000:]}")
        return json.loads(line)

    def close(self) -> None:
        """End the server (its children are all reaped by then)."""
        if self._proc.poll() is None:
            assert self._proc.stdin is not None
            self._proc.stdin.close()
            try:
                self._proc.wait(timeout=10)
            except subprocess.TimeoutExpired:
                self._proc.kill()
                self._proc.wait()

    def __enter__(self) -> ForkServer:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


# ---------------------------------------------------------------------------------------------
# The server's side: this file run as a script.


def _threads() -> int:
    return len(os.listdir("/proc/self/task"))


def _warm_up() -> None:
    """Import the command line and run short commands in this process, output discarded, so that
    the children find their lazy imports done."""
    import contextlib
    import importlib
    import io
    import tempfile

    from haptics.cli.main import main

    for module in ("matplotlib.pyplot", "haptics.experiments.velocity.experiment",
                   "haptics.experiments.velocity.figures", "haptics.experiments.stability.figures",
                   "haptics.experiments.stability.effects", "haptics.experiments.stability.validation",
                   "haptics.link.emulator"):
        importlib.import_module(module)

    with tempfile.TemporaryDirectory() as scratch, contextlib.redirect_stdout(io.StringIO()), \
            contextlib.redirect_stderr(io.StringIO()):
        main(["run", "wall", "--duration", "0.01"])
        main(["config"])
        main(["energy", "--velocity", "encoder", "--duration", "0.01", "--out", scratch])
        main(["zwidth", "--grid", "0.1:1:2,0:0.001:2", "--duration", "0.02", "--workers", "1", "--velocity",
              "encoder", "--out", scratch])


@dataclass
class _Ahead:
    """A child forked ahead of its case, waiting for it: its pid, the pipe its request goes down,
    the pipe its word comes up (``!`` when it calls ``main``, then its result as a JSON line)."""

    pid: int
    request: int
    word: int


def _fork_ahead(scratch: Path) -> _Ahead:
    """Fork the next case's child now, while the current case runs on the other core: a fork of
    this process costs about 8 ms, and its exit as much again, which no case then waits for."""
    if _threads() != 1:
        raise RuntimeError(f"{_threads()} threads in the fork server: forking could leave a lock held")
    sys.stdout.flush()
    sys.stderr.flush()
    request_r, request_w = os.pipe()
    word_r, word_w = os.pipe()
    pid = os.fork()
    if pid == 0:
        _child(request_r, word_w, scratch)
    os.close(request_r)
    os.close(word_w)
    with contextlib.suppress(OSError):  # the child did it first
        os.setpgid(pid, pid)
    return _Ahead(pid, request_w, word_r)


def _child(request_fd: int, word_fd: int, scratch: Path) -> None:
    """The forked case: waits for its request, runs it, says how it ended; never returns."""
    import resource
    import traceback

    code = 1
    try:
        os.setpgid(0, 0)
        for name in os.listdir("/proc/self/fd"):  # the server's pipes to the other children
            if int(name) > 2 and int(name) not in (request_fd, word_fd):
                with contextlib.suppress(OSError):
                    os.close(int(name))
        with os.fdopen(request_fd) as pipe:
            line = pipe.readline()
        if not line:  # the server ended: no case for this child
            os._exit(0)
        request = json.loads(line)
        signal.signal(signal.SIGINT, signal.default_int_handler)
        memory = request["memory_bytes"]
        resource.setrlimit(resource.RLIMIT_AS, (memory, memory))
        size = request["file_size_bytes"]
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)  # a write past the limit fails (EFBIG), as on a full disk
        resource.setrlimit(resource.RLIMIT_FSIZE, (size, size))
        out, err = _outputs(scratch, os.getpid())
        for fd, path, flags in ((0, os.devnull, os.O_RDONLY), (1, out, os.O_WRONLY | os.O_CREAT | os.O_TRUNC),
                                (2, err, os.O_WRONLY | os.O_CREAT | os.O_TRUNC)):
            opened = os.open(path, flags, 0o600)
            os.dup2(opened, fd)
            os.close(opened)
        os.chdir(request["cwd"])
        from haptics.cli.main import main

        try:
            os.write(word_fd, b"!")
            code = main(request["argv"])
        except SystemExit as exit_:  # argparse's usage errors and --help, as the interpreter exits on them
            if exit_.code is None or isinstance(exit_.code, int):
                code = exit_.code or 0
            else:
                print(exit_.code, file=sys.stderr)
                code = 1
        except BaseException:
            traceback.print_exc()
            code = 1
        try:
            sys.stdout.flush()
        except BaseException:
            print("Exception ignored while flushing sys.stdout:", file=sys.stderr)
            traceback.print_exc()
            code = 120
        sys.stderr.flush()
        rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024
        os.write(word_fd, json.dumps({"status": code, "max_rss_bytes": rss}).encode() + b"\n")
    finally:
        os._exit(code)


def _outputs(scratch: Path, pid: int) -> tuple[Path, Path]:
    return scratch / f"{pid}.stdout", scratch / f"{pid}.stderr"


def _run_case(child: _Ahead, request: dict[str, Any], scratch: Path, ahead: Callable[[], None]) -> dict[str, Any]:
    """Give ``child`` its case, call ``ahead`` (the next child's fork) while it runs, and wait for
    its word: its result, or its end without one (killed by a signal, past its time)."""
    started = time.perf_counter()
    os.write(child.request, json.dumps(request).encode() + b"\n")
    os.close(child.request)
    ahead()
    ended = os.pidfd_open(child.pid)  # readable once the child has ended: waited on, not polled
    interrupt = request["interrupt_after_s"]
    deadline = started + request["timeout_s"]
    main_at = None
    said = b""
    waiting = [child.word, ended]
    while True:
        wakes = [deadline] + ([main_at + interrupt] if interrupt is not None and main_at is not None else [])
        wait = min(wakes) - time.perf_counter()
        ready, _, _ = select.select(waiting, [], [], None if wait == math.inf else max(0.0, wait))
        now = time.perf_counter()
        if child.word in ready:
            chunk = os.read(child.word, 4096)
            if not chunk:  # closed: the child has ended, or is ending
                waiting.remove(child.word)
            said += chunk
            if said.startswith(b"!") and main_at is None:
                main_at = now
            if said.endswith(b"\n"):
                result = {**json.loads(said[1:]), "timed_out": False}
                break
        if ended in ready:  # ended without its word: a signal, or killed here
            _, status, usage = os.wait4(child.pid, 0)
            code = os.waitstatus_to_exitcode(status)
            result = {"status": code if code >= 0 else 128 - code, "max_rss_bytes": usage.ru_maxrss * 1024,
                      "timed_out": deadline == math.inf}
            break
        if interrupt is not None and main_at is not None and now >= main_at + interrupt:
            _signal_group(child.pid, signal.SIGINT)
            interrupt = None
        if now >= deadline:
            _signal_group(child.pid, signal.SIGKILL)
            deadline = math.inf  # its end comes next
    elapsed = time.perf_counter() - started
    _signal_group(child.pid, signal.SIGKILL)  # what the case left behind in its group
    os.close(ended)
    os.close(child.word)
    out, err = _outputs(scratch, child.pid)
    answer = {**result, "stdout": _read(out), "stderr": _read(err), "elapsed_s": elapsed}
    out.unlink(missing_ok=True)
    err.unlink(missing_ok=True)
    return answer


def _signal_group(pid: int, signum: int) -> None:
    with contextlib.suppress(ProcessLookupError, PermissionError):
        os.killpg(pid, signum)


def _read(path: Path) -> str:
    with path.open("rb") as f:
        return f.read(_KEEP).decode("utf-8", "replace")


def _reap() -> None:
    """Wait for the children that have ended (their exits were not waited for)."""
    with contextlib.suppress(ChildProcessError):
        while os.waitpid(-1, os.WNOHANG)[0]:
            pass


def _serve() -> None:
    import tempfile

    _warm_up()
    # what exists now is never collected: the children's collections do not touch (and so copy) its pages
    gc.freeze()
    if _threads() != 1:
        print(json.dumps({"ready": False, "threads": _threads()}), flush=True)
        return
    with tempfile.TemporaryDirectory(prefix="haptics-forkserver-") as name:
        scratch = Path(name)
        children = [_fork_ahead(scratch)]
        print(json.dumps({"ready": True}), flush=True)
        for line in sys.stdin:
            _reap()
            child = children.pop()
            answer = _run_case(child, json.loads(line), scratch, lambda: children.append(_fork_ahead(scratch)))
            print(json.dumps(answer), flush=True)
        for child in children:  # told there is no case: it ends
            os.close(child.request)
            os.close(child.word)
            os.waitpid(child.pid, 0)
        _reap()


if __name__ == "__main__":
    _serve()
