"""``mntf``: the umbrella command of the stack.

Each subcommand lives in :mod:`mntf_bringup.commands` with ``add_parser(subparsers)`` and
``run(args) -> int``. A usage error (argparse) exits 2; a failure the product raises on
purpose (:class:`MntfError`) or an operating-system error (a file that cannot be written) ends
the command with one line naming the problem and exit code 1, never a traceback.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence

from mntf_bringup.commands import bags, bench, bundle, demo, explore, fields_bench, launch, segment, world
from mntf_bringup.errors import UsageError
from mntf_common.core.lifetime import interrupt_on_termination
from mntf_common.errors import MntfError

COMMANDS = (launch, bags, segment, fields_bench, bundle, bench, explore, world, demo)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="mntf",
        description="Modular Neural Time Fields navigation stack for ROS 2 Jazzy.",
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    for module in COMMANDS:
        module.add_parser(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    interrupt_on_termination()  # SIGTERM (systemd, docker stop) stops the command like Ctrl-C
    try:
        return int(args.func(args))
    except UsageError as exc:
        print(f"mntf {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except MntfError as exc:
        print(f"mntf {args.command}: error: {exc}", file=sys.stderr)
        return 1
    except OSError as exc:
        where = f" ({exc.filename})" if exc.filename else ""
        print(f"mntf {args.command}: error: {exc.strerror or exc}{where}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        return 130


if __name__ == "__main__":
    sys.exit(main())
