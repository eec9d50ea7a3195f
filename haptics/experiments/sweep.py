"""Executors for a sweep's points: serial, a local process pool, or a Dask distributed cluster.

A sweep is a list of independent tasks and one module-level function applied to each
(:func:`haptics.experiments.stability.zwidth.run_point`). Every task carries its own seed, so the results do not
depend on what runs them, nor in which order: :func:`run_tasks` returns them in the tasks' order.

* ``workers=1``: in this process, one after the other;
* default: a local process pool (``concurrent.futures``), one worker per core, forked where the
  platform can (workers start in milliseconds, with the modules already imported, and a script
  needs no ``if __name__ == "__main__"`` guard), spawned elsewhere. On Linux each worker asks the
  kernel to kill it when its parent dies (``PR_SET_PDEATHSIG``, :mod:`haptics.children`), so no
  worker outlives a sweep that was killed, however it was killed. The workers ignore SIGINT (a
  terminal's Ctrl-C goes to the whole process group): the sweep's process takes it, and an
  interrupted sweep, or one whose task failed, cancels the tasks not started and ends its workers
  instead of waiting for them;
* ``scheduler="tcp://HOST:PORT"``: submitted to an existing ``dask.distributed`` cluster, for
  sweeps that outgrow one machine (its workers must have this package installed). Dask comes with
  the ``cluster`` extra (``pip install 'haptics[cluster]'``), not with the core install. Before the
  client connects, the address is probed: a Dask scheduler greets a new connection at once with a
  short handshake message, so a peer that says nothing within the timeout (a silent listener, an
  HTTP server waiting for its request) or whose first message declares an impossible length (an
  SSH server's banner) is refused in one line instead of hanging or allocating what the bytes
  claim.

A progress line on stderr (``--progress``) is updated as points complete.
"""

from __future__ import annotations

import contextlib
import multiprocessing
import os
import signal
import socket
import struct
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from typing import TYPE_CHECKING, Any, TypeVar

from estimation.errors import ConfigError, HapticsError
from haptics.children import dying_with_this_process

if TYPE_CHECKING:
    from haptics.experiments.progress import Progress

__all__ = ["check_scheduler", "default_workers", "run_tasks"]

T = TypeVar("T")
R = TypeVar("R")

#: Seconds to wait for a Dask scheduler to answer before giving up.
CONNECT_TIMEOUT_S = 5.0
#: The longest first message a Dask scheduler's greeting may declare, bytes (it is tens).
_MAX_GREETING = 1 << 16
#: Whether this platform can block signals (not Windows).
_CAN_BLOCK = hasattr(signal, "pthread_sigmask")


def default_workers() -> int:
    """Every core this process may use."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not on Linux
        return os.cpu_count() or 1


def run_tasks(fn: Callable[[T], R], tasks: Sequence[T], *, workers: int | None = None, scheduler: str | None = None,
              progress: Progress | None = None, connect_timeout_s: float = CONNECT_TIMEOUT_S) -> list[R]:
    """``[fn(t) for t in tasks]``, computed serially, on a local pool or on a Dask cluster.

    Parameters
    ----------
    fn : callable
        A module-level function (it is pickled by name).
    tasks : sequence
        Picklable arguments, one call each.
    workers : int, optional
        Local processes (default: one per core; 1: in this process). Ignored with ``scheduler``.
    scheduler : str, optional
        Address of a Dask scheduler, ``tcp://HOST:PORT``.
    progress : Progress, optional
        Stepped once per completed task.
    connect_timeout_s : float
        How long to wait for the scheduler to answer, s.

    Raises
    ------
    ConfigError
        For a bad worker count, or a scheduler that is not an address or cannot be reached.
    HapticsError
        For a scheduler without Dask installed (the ``cluster`` extra).
    """
    if scheduler is not None:
        return _run_dask(fn, tasks, scheduler, progress, connect_timeout_s)
    n = default_workers() if workers is None else workers
    if isinstance(n, bool) or not isinstance(n, int) or n < 1:
        raise ConfigError("workers", workers, "an integer >= 1")
    if n == 1 or len(tasks) <= 1:
        results = []
        for task in tasks:
            results.append(fn(task))
            if progress is not None:
                progress.step()
        return results
    context = multiprocessing.get_context("fork" if "fork" in multiprocessing.get_all_start_methods() else "spawn")
    out: list[Any] = [None] * len(tasks)
    pool = ProcessPoolExecutor(max_workers=min(n, len(tasks)), mp_context=context, initializer=_worker_start,
                               initargs=(dying_with_this_process(),))
    try:
        # the workers start in the first submit: SIGINT blocked meanwhile, so that each starts with it
        # blocked until it ignores it (a Ctrl-C in between waits in this process, not in a worker)
        with _sigint_blocked():
            futures = {pool.submit(fn, task): i for i, task in enumerate(tasks)}
        for future in as_completed(futures):
            out[futures[future]] = future.result()
            if progress is not None:
                progress.step()
    except BaseException:  # Ctrl-C, or a task's error: what is left is not waited for
        pool.shutdown(wait=False, cancel_futures=True)
        for worker in multiprocessing.active_children():
            worker.terminate()
        raise
    pool.shutdown()
    return out


@contextlib.contextmanager
def _sigint_blocked() -> Iterator[None]:
    """SIGINT blocked for this thread (and what it forks) inside the block, where the platform can
    block signals; one that came meanwhile is taken at its end."""
    mask = signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT}) if _CAN_BLOCK else None
    try:
        yield
    finally:
        if mask is not None:
            signal.pthread_sigmask(signal.SIG_SETMASK, mask)


def _worker_start(die_with_parent: Callable[[], None]) -> None:
    """A pool worker's initializer: SIGINT ignored (the sweep's process handles it, and ends the
    workers), then ``die_with_parent`` (:func:`haptics.children.dying_with_this_process`'s)."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    if _CAN_BLOCK:
        signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGINT})
    die_with_parent()


def _address(scheduler: object) -> tuple[str, int]:
    """``(host, port)`` of ``tcp://HOST:PORT`` (an IPv6 host in brackets), or :class:`ConfigError`."""
    expected = "an address tcp://HOST:PORT (an IPv6 host in brackets: tcp://[::1]:8786)"
    if not (isinstance(scheduler, str) and scheduler.startswith("tcp://")):
        raise ConfigError("scheduler", scheduler, expected)
    host, sep, port = scheduler[len("tcp://"):].rpartition(":")
    if host.startswith("[") and host.endswith("]"):
        host = host[1:-1]
    elif ":" in host:
        host = ""
    if not sep or not host or not port.isdigit() or not 0 < int(port) < 65536:
        raise ConfigError("scheduler", scheduler, expected)
    return host, int(port)


def _probe(scheduler: str, timeout_s: float) -> None:
    """Refuse an address where no Dask scheduler greets a new connection within ``timeout_s``
    (module docstring)."""
    host, port = _address(scheduler)
    try:
        with socket.create_connection((host, port), timeout=timeout_s) as conn:
            conn.settimeout(timeout_s)
            head = b""
            while len(head) < 8:
                chunk = conn.recv(8 - len(head))
                if not chunk:
                    raise ConfigError("scheduler", scheduler, "a Dask scheduler (the peer closed the connection "
                                                              "without a greeting)")
                head += chunk
    except TimeoutError:
        raise ConfigError("scheduler", scheduler, f"a Dask scheduler (no greeting within {timeout_s:g} s: "
                                                  "not a Dask scheduler, or not answering)") from None
    except OSError as error:
        raise ConfigError("scheduler", scheduler, f"a reachable Dask scheduler ({error.strerror or error})") from None
    (length,) = struct.unpack("<Q", head)
    if not 0 < length <= _MAX_GREETING:
        raise ConfigError("scheduler", scheduler, f"a Dask scheduler (its first message declares {length} bytes: "
                                                  "another protocol)")


def check_scheduler(scheduler: str | None) -> None:
    """Refuse, before a sweep starts, a scheduler that is not an address ``tcp://HOST:PORT``
    (:class:`ConfigError`) or one given without Dask installed (:class:`HapticsError`); ``None`` passes."""
    if scheduler is None:
        return
    _address(scheduler)
    try:
        import distributed  # noqa: F401
    except ImportError:
        raise HapticsError("--scheduler needs the Dask cluster extra: pip install 'haptics[cluster]'") from None


def _run_dask(fn: Callable[[T], R], tasks: Sequence[T], scheduler: str, progress: Progress | None,
              timeout_s: float) -> list[R]:
    check_scheduler(scheduler)
    from distributed import Client
    from distributed import as_completed as dask_completed

    _probe(scheduler, timeout_s)
    try:
        client = Client(scheduler, timeout=timeout_s)
    except (OSError, TimeoutError) as error:
        reason = str(error).splitlines()[0] if str(error) else type(error).__name__
        raise ConfigError("scheduler", scheduler, f"a reachable Dask scheduler ({reason})") from None
    try:
        # pure=False: every task is computed, even two equal ones (they carry their own seeds anyway)
        futures = client.map(fn, list(tasks), pure=False)
        index = {f.key: i for i, f in enumerate(futures)}
        out: list[Any] = [None] * len(tasks)
        for future in dask_completed(futures):
            out[index[future.key]] = future.result()
            if progress is not None:
                progress.step()
        return out
    finally:
        client.close()
