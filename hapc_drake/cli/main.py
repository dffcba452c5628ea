"""The `hapc` command line: assembles the commands each concern declares (simulate, compare,
sweep, rig, report, plot, replay, bench, scenarios, protocol identify, identify, model import)
and turns their errors into one line and exit code 2."""

import argparse
import os
import sys
import typing

from hapc_drake import __version__
from hapc_drake.animation import command as animation_command
from hapc_drake.bench import command as bench_command
from hapc_drake.cli.common import CommandError, UsageError
from hapc_drake.comparison import command as comparison_command
from hapc_drake.config import command as config_command
from hapc_drake.config.typed_yaml import ConfigError, clipped
from hapc_drake.identification import command as identification_command
from hapc_drake.model_import import command as model_import_command
from hapc_drake.results import command as results_command
from hapc_drake.rig import command as rig_command
from hapc_drake.sim import command as sim_command
from hapc_drake.sim.errors import SimulationDivergedError
from hapc_drake.sweeping import command as sweep_command

COMMANDS = (sim_command, comparison_command, sweep_command, rig_command, results_command,
            animation_command, bench_command, config_command, identification_command,
            model_import_command)
# The results folders `hapc plot` redraws besides a run's and a rig session's, each declared by
# the concern that writes it (results does not import the concerns above it).
PLOTTED_FOLDERS = (comparison_command.COMPARISON_FOLDER, sweep_command.SWEEP_FOLDER)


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
        if command is results_command:
            command.add_command(sub, PLOTTED_FOLDERS)
        else:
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
    except Exception as err:  # the command's edge: one line, never a traceback
        if os.environ.get(TRACEBACK_ENV):
            raise
        print(f"hapc: error: {unexpected(args.command, err)}", file=sys.stderr)
        return 2


TRACEBACK_ENV = "HAPC_TRACEBACK"  # set (to anything) to see a traceback instead


def unexpected(command: str, err: Exception) -> str:
    """One line for an error no check foresaw: what was being done, the error's kind and a
    short form of what it says (OSError: the file and the system's reason)."""
    if isinstance(err, OSError) and err.strerror:
        name = f"{clipped(str(err.filename))}: " if err.filename else ""
        return f"hapc {command}: {name}{err.strerror}"
    if isinstance(err, RecursionError):
        return f"hapc {command}: an input is nested too deeply to read"
    if isinstance(err, MemoryError):
        return f"hapc {command}: out of memory"
    said = clipped(str(err))
    return (f"hapc {command}: unexpected {type(err).__name__}{': ' if said else ''}{said} "
            f"(set {TRACEBACK_ENV}=1 to see where)")


if __name__ == "__main__":
    sys.exit(main())
