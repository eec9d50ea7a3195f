"""Helpers shared by the benchmark scripts: the environment they ran in, tables, quartiles."""

from __future__ import annotations

import gc
import os
import platform
import statistics
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from typing import Any

import numpy as np


def environment() -> dict[str, Any]:
    """Versions and machine, for a benchmark's JSON output."""
    import mujoco

    return {
        "python": platform.python_version(),
        "numpy": np.__version__,
        "mujoco": mujoco.__version__,
        "machine": platform.machine(),
        "cpus": os.cpu_count(),
    }


def iqr(values: Sequence[float]) -> list[float]:
    """First and third quartiles."""
    q = statistics.quantiles(values, n=4)
    return [q[0], q[2]]


def format_table(header: Sequence[str], rows: Sequence[Sequence[str]]) -> str:
    """A plain-text table, first column left-aligned and the others right-aligned."""
    widths = [max(len(r[c]) for r in [header, *rows]) for c in range(len(header))]

    def line(cells: Sequence[str]) -> str:
        return "  ".join(cell.ljust(w) if c == 0 else cell.rjust(w)
                         for c, (cell, w) in enumerate(zip(cells, widths, strict=True))).rstrip()

    return "\n".join([line(header), "  ".join("-" * w for w in widths), *(line(r) for r in rows)])


@contextmanager
def gc_paused(collect: bool = False) -> Iterator[None]:
    """The garbage collector off inside the block (after a collection, with ``collect``), and
    back as it was after it."""
    enabled = gc.isenabled()
    if collect:
        gc.collect()
    gc.disable()
    try:
        yield
    finally:
        if enabled:
            gc.enable()
