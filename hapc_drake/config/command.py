"""`hapc scenarios`: list the bundled scenarios."""

import argparse

from hapc_drake.config.data_files import scenarios_dir


def cmd_scenarios(_: argparse.Namespace) -> int:
    """List the bundled scenarios."""
    for file in sorted(scenarios_dir().glob("*.yaml")):
        print(f"{file.stem:24s} {file}")
    return 0


def add_command(sub: argparse._SubParsersAction) -> None:
    """Declare the command on the `hapc` parser."""
    lst = sub.add_parser("scenarios", help="list the bundled scenarios")
    lst.set_defaults(run=cmd_scenarios)
