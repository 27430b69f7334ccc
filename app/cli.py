"""The ``transition-study`` command line: one sub-command per module in :mod:`app.commands`."""

from __future__ import annotations

import argparse
import importlib
import logging
import sys
from collections.abc import Sequence

from stimuli.errors import StimuliError

# Each module defines ``register(subparsers) -> None`` adding its sub-command(s) with
# ``set_defaults(handler=...)``; a handler takes the parsed namespace and returns an exit status.
COMMAND_MODULES: tuple[str, ...] = (
    "app.commands.run",
    "app.commands.demo",
    "app.commands.cost_matrix",
    "app.commands.transitions",
    "app.commands.roles",
    "app.commands.export",
    "app.commands.analyze",
    "app.commands.propose_labels",
    "app.commands.fit",
    "app.commands.crossval",
    "app.commands.stimuli",
    "app.commands.reproduce",
    "app.commands.users",
)

EXIT_USAGE = 2


def build_parser() -> argparse.ArgumentParser:
    """The full argument parser with every available sub-command."""
    parser = argparse.ArgumentParser(
        prog="transition-study",
        description=(
            "Pick transition points between motion-capture segments with the Lee et al. cost "
            "metric, fit its weights, run the perceptual user study and analyse it."
        ),
    )
    parser.add_argument("-v", "--verbose", action="store_true", help="log debug messages")
    subparsers = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name in COMMAND_MODULES:
        try:
            module = importlib.import_module(name)
        except ModuleNotFoundError as exc:
            if exc.name == name:  # that command is not written yet
                continue
            raise
        module.register(subparsers)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``transition-study`` console script."""
    parser = build_parser()
    args = parser.parse_args(argv)
    logging.basicConfig(
        level=logging.DEBUG if args.verbose else logging.INFO,
        format="%(levelname)s %(name)s: %(message)s",
    )
    handler = getattr(args, "handler", None)
    if handler is None:
        parser.print_help()
        return EXIT_USAGE
    try:
        status: int = handler(args)
    except (StimuliError, FileNotFoundError, IsADirectoryError) as exc:
        sys.stderr.write(f"transition-study {args.command}: error: {exc}\n")
        return EXIT_USAGE
    except KeyboardInterrupt:
        sys.stderr.write("interrupted\n")
        return 130
    return status


if __name__ == "__main__":
    raise SystemExit(main())
