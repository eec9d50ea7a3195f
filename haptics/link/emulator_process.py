"""``haptics emulate`` as a child process, for tests, benchmarks and scripts.

``with EmulatorProcess("wall", link_path=path) as board: ...`` starts the emulator, waits for the
port name it prints, and on exit stops it (SIGINT) and keeps its counters in ``board.counters``.
The emulator dies with the process that started it, however that one dies (on Linux: SIGTERM
from the kernel, :mod:`haptics.children`), and then closes its pseudo-terminal and removes its
link path as on SIGINT.
"""

from __future__ import annotations

import json
import signal
import subprocess
import sys
import tempfile
from pathlib import Path
from types import TracebackType
from typing import Any

from estimation.errors import HapticsError
from haptics.children import dying_with_this_process

__all__ = ["EmulatorProcess"]


class EmulatorProcess:
    """A board emulator in its own process (see the module docstring).

    Parameters
    ----------
    scene : str
        The scenario whose device and hand the board runs.
    link_path : Path, optional
        The stable path to the port (needed to reconnect after an injected unplug).
    inject : str
        ``--inject`` text (``KIND@TICK[:S],...``).
    firmware : bool
        The board logic is the firmware's C core (``--firmware``).
    extra : tuple of str
        Further ``haptics emulate`` arguments.
    """

    def __init__(self, scene: str = "wall", *, link_path: Path | None = None, inject: str = "",
                 firmware: bool = False, extra: tuple[str, ...] = ()) -> None:
        self.args = [sys.executable, "-m", "haptics", "emulate", scene, *(("--firmware",) if firmware else ()), *extra]
        if link_path is not None:
            self.args += ["--link", str(link_path)]
        if inject:
            self.args += ["--inject", inject]
        self.port = ""
        self.counters: dict[str, Any] = {}

    def __enter__(self) -> EmulatorProcess:
        # stderr to a file: a pipe nobody reads while the board runs could fill and block it
        self._stderr = tempfile.TemporaryFile(mode="w+")
        self.proc = subprocess.Popen(self.args, stdout=subprocess.PIPE, stderr=self._stderr, text=True,
                                     preexec_fn=dying_with_this_process(signal.SIGTERM))
        line = self.proc.stdout.readline()
        if not line.startswith("port: "):
            self._wait()
            self._stderr.seek(0)
            error = self._stderr.read().strip().splitlines()
            self._stderr.close()
            raise HapticsError(f"the emulator did not start: {error[-1] if error else line!r}")
        self.port = line.split(": ", 1)[1].strip()
        return self

    def _wait(self) -> str:
        """The rest of the emulator's output once it has ended (killed if it does not within 10 s)."""
        try:
            out, _ = self.proc.communicate(timeout=10)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            out, _ = self.proc.communicate()
        return out

    def stop(self) -> dict[str, Any]:
        """SIGINT, wait, and the emulator's counters (empty if it ended without printing them)."""
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGINT)
        lines = self._wait().strip().splitlines()
        self._stderr.close()
        self.counters = json.loads(lines[-1]) if lines and lines[-1].startswith("{") else {}
        return self.counters

    def __exit__(self, kind: type[BaseException] | None, value: BaseException | None,
                 traceback: TracebackType | None) -> None:
        self.stop()
