"""Subcommand of ``haptics`` (see :mod:`haptics.cli.main`): ``export``, a recording to Parquet,
CSV, MATLAB or MCAP (docs/export.md)."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

__all__ = ["add_parsers"]


def add_parsers(sub: argparse._SubParsersAction) -> None:
    """Register ``export`` on ``sub``."""
    ex = sub.add_parser("export", help="export a recording to Parquet, CSV, MATLAB or MCAP")
    ex.add_argument("file", type=Path, help="a .rrd file written by haptics run --record")
    ex.add_argument("--to", type=Path, required=True, metavar="OUT",
                    help="the file to write; its suffix picks the format: .parquet, .csv (each with the events "
                         "beside it), .mat or .mcap")
    ex.set_defaults(handler=_export)


def _export(args: argparse.Namespace) -> int:
    from haptics.record.export import check_output, export, tables
    from haptics.record.replay import read_recording

    check_output(args.to)  # an unknown suffix or a missing package, before the recording is read
    recording = read_recording(args.file)
    for warning in recording.warnings(args.file):
        print(f"haptics: warning: {warning}", file=sys.stderr)
    t = tables(recording)
    written = export(t, args.to)
    events = sum(len(rows) for rows in t.events.values())
    print(f"{args.file}: {t.ticks} ticks, {len(t.columns)} columns, {events} event{'' if events == 1 else 's'} -> "
          f"{', '.join(str(p) for p in written)}")
    return 0
