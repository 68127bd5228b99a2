"""The ``./hierplan`` command line: one entry point, one module per subcommand.

Each module in :mod:`hierplan.cli.commands` defines ``register(subparsers)``, which adds its
subcommand(s) and sets ``func`` to a callable taking the parsed arguments and returning the
exit code. Modules are discovered, so adding a subcommand touches no shared file.

Exit codes shared by every subcommand: 0 success, 1 a well-formed request that has no answer
(e.g. unreachable goal), 2 invalid input (bad file, bad argument).
"""

from __future__ import annotations

import argparse
import importlib
import pkgutil
import sys
from collections.abc import Sequence

from hierplan import __version__
from hierplan.errors import HierplanError

__all__ = ["EXIT_INVALID", "EXIT_NO_ANSWER", "EXIT_OK", "build_parser", "main"]

EXIT_OK = 0
EXIT_NO_ANSWER = 1
EXIT_INVALID = 2


def build_parser() -> argparse.ArgumentParser:
    """The full argument parser with every discovered subcommand."""
    parser = argparse.ArgumentParser(
        prog="hierplan",
        description="Hierarchical motion planning in obstacle-rich environments (ROS 2 Jazzy).",
    )
    parser.add_argument("--version", action="version", version=f"hierplan {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    from hierplan.cli import commands

    names = sorted(m.name for m in pkgutil.iter_modules(commands.__path__))
    for name in names:
        module = importlib.import_module(f"hierplan.cli.commands.{name}")
        module.register(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line; returns the exit code."""
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        code: int = args.func(args)
    except HierplanError as exc:
        print(f"hierplan {args.command}: error: {exc}", file=sys.stderr)
        return EXIT_INVALID
    except KeyboardInterrupt:
        return 130
    return code
