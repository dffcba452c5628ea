"""The `hapc` command line: assembles the commands each concern declares (simulate, compare,
sweep, rig, report, plot, replay, bench, scenarios, protocol identify, identify, model import)
and turns their errors into one line and exit code 2."""

import argparse
import sys
import typing

from hapc_drake import __version__
from hapc_drake.animation import command as animation_command
from hapc_drake.bench import command as bench_command
from hapc_drake.cli.common import CommandError, UsageError
from hapc_drake.comparison import command as comparison_command
from hapc_drake.config import command as config_command
from hapc_drake.config.typed_yaml import ConfigError
from hapc_drake.identification import command as identification_command
from hapc_drake.model_import import command as model_import_command
from hapc_drake.results import command as results_command
from hapc_drake.rig import command as rig_command
from hapc_drake.sim import command as sim_command
from hapc_drake.sim.errors import SimulationDivergedError
from hapc_drake.sweep import command as sweep_command

COMMANDS = (sim_command, comparison_command, sweep_command, rig_command, results_command,
            animation_command, bench_command, config_command, identification_command,
            model_import_command)


class HapcParser(argparse.ArgumentParser):
    """argparse, with a bad argument said in one `hapc: error:` line (exit code 2), as every
    other refused input is."""

    def error(self, message: str) -> typing.NoReturn:
        """Print the one line and exit 2."""
        where = "" if self.prog == "hapc" else f"{self.prog}: "
        self.exit(2, f"hapc: error: {where}{message} (see {self.prog} --help)\n")


def build_parser() -> argparse.ArgumentParser:
    """The `hapc` parser with every concern's subcommands."""
    parser = HapcParser(
        prog="hapc", description="Hybrid adaptive path control (HAPC) of a patient, an "
        "exoskeleton and FES: simulate the paper's scenarios on Drake.")
    parser.add_argument("--version", action="version", version=f"hapc-drake {__version__}")
    sub = parser.add_subparsers(dest="command", required=True)
    for command in COMMANDS:
        command.add_command(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    try:
        args = build_parser().parse_args(argv)
    except SystemExit as done:  # --help, --version, or a bad argument (already said)
        return int(done.code or 0)
    try:
        return args.run(args)
    except (ConfigError, FileNotFoundError, FileExistsError, UsageError, CommandError,
            SimulationDivergedError) as err:
        print(f"hapc: error: {err}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("hapc: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
