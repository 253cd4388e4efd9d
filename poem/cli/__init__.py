"""``poem``: the command line — train, config, evaluate, scripted, study, shapley, ablation,
report, render, watch (``poem COMMAND --help`` for each).

Every command validates its input before any work starts and names what is wrong. The commands
live in :mod:`~poem.cli.train`, :mod:`~poem.cli.analysis` and :mod:`~poem.cli.viz`; this module
builds the parser and is the one error handler (:func:`run_command`).
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence

from poem.errors import UserError


def build_parser() -> argparse.ArgumentParser:
    """The ``poem`` parser with every command."""
    from poem.cli import analysis, train, viz

    p = argparse.ArgumentParser(prog="poem", description=__doc__)
    sub = p.add_subparsers(dest="command", required=True)
    train.add_subcommands(sub)
    analysis.add_subcommands(sub)
    viz.add_subcommands(sub)
    return p


def _mujoco_loads() -> str | None:
    """None if MuJoCo imports; else what is wrong (``MUJOCO_GL`` naming a GL backend that cannot
    load makes the import itself fail)."""
    import os

    try:
        import mujoco  # noqa: F401
    except Exception as exc:  # noqa: BLE001 (any failure of the GL backend's loader)
        gl = os.environ.get("MUJOCO_GL")
        if gl is None:
            return f"MuJoCo cannot be imported: {type(exc).__name__}: {exc}"
        return (
            f"MuJoCo cannot load the GL backend MUJOCO_GL={gl!r} ({type(exc).__name__}: "
            f"{exc}); for MUJOCO_GL=egl install libegl1 (Debian: apt install libegl1), or "
            "unset MUJOCO_GL (only rendering needs it)"
        )
    return None


def main(argv: Sequence[str] | None = None) -> int:
    problem = _mujoco_loads()
    if problem is not None:
        print(f"poem: error: {problem}", file=sys.stderr)
        return 2
    import warnings

    from poem.analysis.runs import RunConfigWarning
    from poem.store.checkpoint import CheckpointWarning

    shown = warnings.showwarning

    def plain(message, category, filename, lineno, file=None, line=None):
        if issubclass(category, CheckpointWarning | RunConfigWarning):
            print(f"poem: warning: {message}", file=sys.stderr)
        else:
            shown(message, category, filename, lineno, file, line)

    args = build_parser().parse_args(argv)
    warnings.showwarning = plain
    try:
        return run_command(args)
    finally:
        warnings.showwarning = shown


def run_command(args: argparse.Namespace) -> int:
    """``args.func(args)``; a :class:`~poem.errors.UserError` (or a missing or existing file
    named by the user) prints ``poem <command>: error: <message>`` and exits 2, Ctrl-C exits
    130, and any other exception is a bug and propagates with its traceback."""
    try:
        return int(args.func(args))
    except (UserError, FileExistsError, FileNotFoundError) as exc:
        print(f"poem {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"poem {args.command}: interrupted", file=sys.stderr)
        return 130
