"""What `hapc plot` knows of a results folder's kind: the files that mark it and how its figures
are found. Each concern that writes a results folder declares its kind where it lives — a run or
rig session in results.replot, a comparison in comparison.command, a sweep in sweeping.command —
and the command line hands the list to `hapc plot` (hapc_drake.cli.main), so that results never
imports the concerns above it. Light on purpose (no matplotlib): the kinds are declared while the
`hapc` parser is built; their figures are found, and drawn, only by `hapc plot`."""

from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

Draw = Callable[[Path], list[Path]]  # draws into a folder, returns the files drawn


class NotResultsFolderError(ValueError):
    """A folder holding none of the files a results folder is recognised by."""


@dataclass
class FolderFigures:
    """The figures of one results folder that can be drawn (by name), the notes on those that
    cannot, and its sub-folders' (a comparison's variants, a sweep's kept cases)."""

    folder: Path
    kind: str
    where: Path  # this folder's place below the top folder (`.` for the top)
    draws: list[tuple[tuple[str, ...], Draw]] = field(default_factory=list)  # files, how
    notes: list[str] = field(default_factory=list)
    parts: list["FolderFigures"] = field(default_factory=list)

    def all(self) -> list["FolderFigures"]:
        """This folder and every folder below it, in drawing order."""
        return [self, *(f for part in self.parts for f in part.all())]


@dataclass(frozen=True)
class FolderKind:
    """A kind of results folder: any one of `files` marks it; `written_by` says what writes it
    (in the message for a folder of no kind); `figures(folder, where)` finds what it can draw
    (`where`: the folder's place below the top folder)."""

    files: tuple[str, ...]
    written_by: str
    figures: Callable[[Path, Path], FolderFigures]

    def marks(self, folder: Path) -> bool:
        """Whether `folder` holds one of the files of this kind."""
        return any((folder / f).is_file() for f in self.files)

    def said(self) -> str:
        """The kind's files and writer, as the message for a folder of no kind lists them."""
        return f"{' or '.join(self.files)} ({self.written_by})"
