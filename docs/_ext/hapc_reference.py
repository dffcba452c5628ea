"""Reference pages generated at build time from the code itself, so they cannot drift from it.

Directives (in MyST pages):

- ``{hapc-cli}``: every `hapc` command and subcommand, from `hapc_drake.cli.main.build_parser()`
  (walking argparse's subparsers): its usage, description and each argument with its help.
- ``{hapc-fields}``: `hapc_drake.config.command.fields_table()`, every numeric scenario and
  subject field with its default and allowed range (as `hapc scenarios --fields` prints it).
- ``{hapc-modules} PACKAGE``: an autodoc entry for each module of PACKAGE (`:kind: functions`,
  the default: the module's public members; `:kind: systems`: its Drake LeafSystem classes),
  through `{eval-rst}` (autodoc writes reStructuredText: it does not run in a MyST fence).
- ``{hapc-example} PATH``: an example script: its docstring as text, then its code.

Each renders Markdown through MyST's own renderer, so its headings get the same anchors
(`myst_heading_anchors`) as written ones and links to them are checked."""

from __future__ import annotations

import argparse
import ast
import functools
import importlib
import inspect
import pkgutil
import re
from pathlib import Path

from docutils.parsers.rst import directives
from sphinx.application import Sphinx
from sphinx.util.docutils import SphinxDirective

USAGE_WIDTH = 88  # the usage lines' width, fixed (not the terminal's)
_MD_SPECIAL = re.compile(r"([\\*_\[\]<>|#!~{}$&+])")


def md_text(text: str) -> str:
    """Plain help text as Markdown: `code spans` kept, every other Markdown character escaped,
    and lines joined (a table cell is one line)."""
    parts = re.split(r"(`[^`]+`)", " ".join(text.split()))
    return "".join(p if p.startswith("`") and p.endswith("`") and len(p) > 1
                   else _MD_SPECIAL.sub(r"\\\1", p) for p in parts)


def slug(text: str) -> str:
    """A label for a generated heading (`hapc rig` -> `cli-hapc-rig`)."""
    return re.sub(r"[^a-z0-9]+", "-", text.lower()).strip("-")


class MystDirective(SphinxDirective):
    """A directive that writes Markdown and renders it in place (headings included)."""

    def render_markdown(self, text: str) -> list:
        renderer = getattr(self.state, "_renderer", None)
        if renderer is None:
            raise self.error(f"{self.name} is for MyST (Markdown) pages only")
        self.env.note_reread()  # generated from code: read again on every build, not cached
        renderer.nested_render_text(text, self.lineno)
        return []


# ------------------------------------------------------------------------------------- CLI

def _formatter(parser: argparse.ArgumentParser) -> argparse.HelpFormatter:
    try:
        return parser.formatter_class(prog=parser.prog, width=USAGE_WIDTH)
    except TypeError:
        return argparse.HelpFormatter(prog=parser.prog, width=USAGE_WIDTH)


def _usage(parser: argparse.ArgumentParser) -> str:
    fmt = _formatter(parser)
    fmt.add_usage(parser.usage, parser._actions, parser._mutually_exclusive_groups)
    return fmt.format_help().strip()


def _subcommands(parser: argparse.ArgumentParser):
    """(name, help, subparser) of each subcommand, in declaration order."""
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            helps = {a.dest: a.help for a in action._choices_actions}
            seen = set()
            for name, sub in action.choices.items():
                if id(sub) in seen:  # an alias
                    continue
                seen.add(id(sub))
                yield name, helps.get(name), sub


def _argument_rows(parser: argparse.ArgumentParser) -> list[str]:
    fmt = _formatter(parser)
    rows = []
    for action in parser._actions:
        if isinstance(action, (argparse._HelpAction, argparse._SubParsersAction)):
            continue
        if action.help == argparse.SUPPRESS:
            continue
        invocation = fmt._format_action_invocation(action)
        help_text = fmt._expand_help(action) if action.help else ""
        default = action.default
        if (action.option_strings and default not in (None, False, [], argparse.SUPPRESS)
                and not isinstance(action, (argparse._VersionAction, argparse._StoreConstAction))
                and "default" not in help_text):
            help_text += f" (default: {default})"
        if action.required and action.option_strings:
            help_text += " (required)"
        rows.append(f"| `{invocation}` | {md_text(help_text)} |")
    return rows


def cli_markdown(parser: argparse.ArgumentParser, level: int = 2, help_text: str | None = None,
                 top: bool = True) -> str:
    """One section per command (level 2) and subcommand (level 3, ...)."""
    out = []
    if not top:
        out += [f"({slug('cli ' + parser.prog)})=", f"{'#' * level} {parser.prog}", ""]
    description = parser.description or help_text
    out += ["```text", _usage(parser), "```", ""]
    if description:
        out += [md_text(description), ""]
    rows = _argument_rows(parser)
    subs = list(_subcommands(parser))
    if rows:
        out += ["| argument | meaning |", "|---|---|", *rows, ""]
    if subs:
        out += ["| command | what it does |", "|---|---|"]
        out += [f"| [`{sub.prog}`](#{slug(sub.prog)}) | {md_text(h or '')} |"
                for _, h, sub in subs]
        out += [""]
    for _, h, sub in subs:
        out.append(cli_markdown(sub, level if top else level + 1, h, top=False))
    return "\n".join(out)


class HapcCli(MystDirective):
    """Every `hapc` command, generated from the parser the command line uses."""

    def run(self) -> list:
        from hapc_drake.cli.main import build_parser

        return self.render_markdown(cli_markdown(build_parser()))


# ---------------------------------------------------------------------------------- fields

class HapcFields(MystDirective):
    """The fields table `hapc scenarios --fields` prints."""

    def run(self) -> list:
        from hapc_drake.config.command import fields_table

        return self.render_markdown(fields_table())


# ----------------------------------------------------------------------------------- API

def _modules(package: str) -> list[str]:
    pkg = importlib.import_module(package)
    return sorted(f"{package}.{m.name}" for m in pkgutil.iter_modules(pkg.__path__)
                  if not m.name.startswith("_"))


class HapcModules(MystDirective):
    """An autodoc entry (with a heading) for each module of a package."""

    required_arguments = 1
    option_spec = {"kind": lambda arg: directives.choice(arg, ("functions", "systems"))}

    def run(self) -> list:
        kind = self.options.get("kind", "functions")
        out = []
        for name in _modules(self.arguments[0]):
            module = importlib.import_module(name)
            if kind == "systems":
                from pydrake.systems.framework import LeafSystem

                classes = [c for _, c in inspect.getmembers(module, inspect.isclass)
                           if issubclass(c, LeafSystem) and c.__module__ == name]
                for cls in classes:
                    out += [f"### `{cls.__name__}`", "", "```{eval-rst}",
                            f".. autoclass:: {name}.{cls.__name__}", "   :show-inheritance:",
                            "```", ""]
            else:
                out += [f"### `{name}`", "", "```{eval-rst}", f".. automodule:: {name}",
                        "   :members:", "```", ""]
        return self.render_markdown("\n".join(out))


# ------------------------------------------------------------------------------- examples

class HapcExample(MystDirective):
    """An example script: a heading, its docstring as the text, then its code."""

    required_arguments = 1

    def run(self) -> list:
        _, path = self.env.relfn2path(self.arguments[0], self.env.docname)
        file = Path(path)
        if not file.is_file():
            raise self.error(f"hapc-example: no such file {self.arguments[0]} ({file})")
        self.env.note_dependency(str(file))
        source = file.read_text(encoding="utf-8")
        tree = ast.parse(source)
        doc = ast.get_docstring(tree)
        if not doc:
            raise self.error(f"hapc-example: {file.name} has no docstring")
        start = tree.body[0].end_lineno + 1  # the docstring is the first statement
        lines = source.splitlines()
        while start <= len(lines) and not lines[start - 1].strip():
            start += 1
        return self.render_markdown("\n".join([
            f"(example-{slug(file.stem)})=", f"## `{file.name}`", "", doc, "",
            f"```{{literalinclude}} {self.arguments[0]}", ":language: python",
            f":caption: examples/{file.name}", f":lines: {start}-", ":lineno-match:", "```",
            ""]))


@functools.cache
def _aliases() -> dict[str, str]:
    """Type aliases autodoc would spell out (numpy's ArrayLike is a union of nine), by name."""
    from numpy.typing import ArrayLike
    from sphinx.util.typing import stringify_annotation

    return {stringify_annotation(ArrayLike, mode): "ArrayLike"
            for mode in ("smart", "fully-qualified-except-typing", "fully-qualified")}


def tidy_signature(app, what, name, obj, options, signature, return_annotation):
    """Signatures as they read in the source: numpy's ArrayLike by its name, and a dataclass
    field's `<factory>` default as `...` (`<factory>` is not Python: the signature's parser
    would fall back to splitting at commas, `dict[str`, and lose its links)."""
    texts = [signature or "", return_annotation or ""]
    for i, text in enumerate(texts):
        for long, short in sorted(_aliases().items(), key=lambda kv: -len(kv[0])):
            text = text.replace(long, short)
        texts[i] = text.replace("<factory>", "...")
    if texts == [signature or "", return_annotation or ""]:
        return None
    return texts[0] or signature, texts[1] or return_annotation


def setup(app: Sphinx) -> dict:
    app.connect("autodoc-process-signature", tidy_signature)
    app.add_directive("hapc-cli", HapcCli)
    app.add_directive("hapc-fields", HapcFields)
    app.add_directive("hapc-modules", HapcModules)
    app.add_directive("hapc-example", HapcExample)
    return {"version": "1", "parallel_read_safe": True, "parallel_write_safe": True}
