"""`hapc scenarios`: list the bundled scenarios, or every numeric field's allowed range."""

import argparse

from hapc_drake.config.data_files import scenarios_dir


def fields_table() -> str:
    """The scenario's and the subject's ranged fields as a Markdown table (README)."""
    from hapc_drake.config.scenario import Scenario
    from hapc_drake.config.subject import Subject
    from hapc_drake.config.typed_yaml import field_reference

    lines = ["| file | field | default | allowed |", "|---|---|---|---|"]
    for file, cls in (("scenario", Scenario), ("subject", Subject)):
        lines += [f"| {file} | `{path}` | {default} | {allowed} |"
                  for path, default, allowed in field_reference(cls)]
    return "\n".join(lines)


def cmd_scenarios(args: argparse.Namespace) -> int:
    """List the bundled scenarios (or, with --fields, the allowed range of every field)."""
    if args.fields:
        print(fields_table())
        return 0
    for file in sorted(scenarios_dir().glob("*.yaml")):
        print(f"{file.stem:24s} {file}")
    return 0


def add_command(sub: argparse._SubParsersAction) -> None:
    """Declare the command on the `hapc` parser."""
    lst = sub.add_parser("scenarios", help="list the bundled scenarios",
                         description="List the bundled scenarios; with --fields, every numeric "
                         "field of the scenario and subject files with its default and the "
                         "range allowed.")
    lst.add_argument("--fields", action="store_true",
                     help="print every numeric field's default and allowed range")
    lst.set_defaults(run=cmd_scenarios)
