"""Session recording: a CSV written incrementally so that a crash loses at most the last second.

`IncrementalCsv` formats each row into one complete line, buffers the lines in memory and
hands them to the OS at least once per second of wall time (while rows arrive) and on close.
A killed process (SIGKILL, segfault) therefore leaves every flushed line intact: what reached
the OS survives the process; at most the unflushed last second is lost, and at most the last
line can be partial (only if the kill lands inside the write itself). Plain Python, no Drake.
"""

from __future__ import annotations

import errno
import os
import re
import threading
import time
from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np

DEFAULT_FLUSH_INTERVAL_S = 1.0
"""Longest time rows wait in memory before they are handed to the OS."""
DEFAULT_DIGITS = 6
"""Significant digits of a float written with the default format."""

_PLAIN_FLOATS = frozenset((float, np.float64))
_NEEDS_QUOTING = re.compile(r'[,"\r\n]').search

Cell = float | int | bool | str | np.generic


def csv_text(text: str) -> str:
    """`text` as one CSV field: quoted (RFC 4180, doubled quotes) only if it needs to be."""
    if _NEEDS_QUOTING(text) is None:
        return text
    return '"' + text.replace('"', '""') + '"'


def format_cell(value: Cell, spec: str | None = None, digits: int = DEFAULT_DIGITS) -> str:
    """One value as CSV text: a str is taken as preformatted, else `format(value, spec)`.

    Without a spec: floats with `digits` significant digits (compact, not repr-exact), ints in
    full, bools as 1/0; NaN and ±inf are written as nan / inf / -inf.
    """
    if isinstance(value, str):
        return csv_text(value)
    if spec is not None:
        return format(value, spec)
    if isinstance(value, float):  # includes np.float64
        return format(value, f".{digits}g")
    if isinstance(value, bool | np.bool_):
        return "1" if value else "0"
    if isinstance(value, int | np.integer):
        return str(int(value))
    return format(float(value), f".{digits}g")


class IncrementalCsv:
    """A CSV recording that is always readable up to (at most) its last second.

    Refuses to overwrite an existing file (FileExistsError naming the path). The header goes
    to the OS at once. `append` is cheap (format one line, keep it in memory); when the last
    flush is at least `flush_interval_s` old, that `append` flushes every buffered line with
    one write + `file.flush()` (the lines are then in the OS page cache, which survives the
    death of the process). Rows are only flushed from `append`, `flush_if_due` and `close`: a
    loop that stops calling them (hung) keeps up to its last second in memory.

    `fsync=True` additionally asks the OS to put the data on the disk after every flush, which
    protects against power loss or a kernel crash; as fsync can block for tens of ms it runs
    in a background thread, never in the 100 Hz loop (close does a final fsync inline).

    `formats` gives a `format()` spec per column (None = default, see `format_cell`); str
    values are written as given, so a caller may preformat any cell.
    """

    def __init__(
        self,
        path: str | os.PathLike[str],
        header: Sequence[str],
        *,
        formats: Sequence[str | None] | None = None,
        digits: int = DEFAULT_DIGITS,
        flush_interval_s: float = DEFAULT_FLUSH_INTERVAL_S,
        fsync: bool = False,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        """Create `path` (which must not exist) and write the header line."""
        header = [str(h) for h in header]
        if not header:
            raise ValueError("a recording needs at least one column")
        if len(set(header)) != len(header):
            dups = sorted({h for h in header if header.count(h) > 1})
            raise ValueError(f"duplicate column names {dups}")
        if formats is not None and len(formats) != len(header):
            raise ValueError(f"{len(formats)} formats for {len(header)} columns")
        if not flush_interval_s > 0.0:
            raise ValueError(f"flush_interval_s must be > 0, got {flush_interval_s}")
        self.path = Path(path)
        self.header = header
        self.flush_interval_s = float(flush_interval_s)
        self.rows = 0
        self._specs: list[str | None] = [None] * len(header) if formats is None else list(formats)
        self._digits = int(digits)
        self._float_spec = f".{self._digits}g"
        self._clock = clock
        self._lines: list[str] = []
        try:
            # "x": exclusive creation, never truncates; held open for the session, closed in close()
            self._file = open(self.path, "xb")  # noqa: SIM115
        except FileExistsError:
            raise FileExistsError(
                errno.EEXIST, "recording already exists; refusing to overwrite", str(self.path)
            ) from None
        self._fsync = fsync
        self._fsync_wanted = threading.Event()
        self._fsync_error: OSError | None = None
        self._closing = False
        self._thread: threading.Thread | None = None
        if fsync:
            self._thread = threading.Thread(
                target=self._fsync_loop, name=f"fsync {self.path.name}", daemon=True
            )
            self._thread.start()
        self._lines.append(",".join(csv_text(h) for h in header) + "\n")
        self._last_flush_s = clock()
        self.flush()

    @property
    def closed(self) -> bool:
        """Whether `close` has run."""
        return self._file.closed

    def append(self, row: Sequence[Cell]) -> None:
        """Add one row (one value per column); flushes when the last flush is old enough."""
        if len(row) != len(self.header):
            raise ValueError(f"row has {len(row)} values, the header {len(self.header)} columns")
        if self._file.closed:
            raise ValueError(f"recording {self.path} is closed")
        digits, g = self._digits, self._float_spec
        # Fast path for the common cell (a float with the default format), else `format_cell`.
        cells = [
            format(v, g) if s is None and type(v) in _PLAIN_FLOATS else format_cell(v, s, digits)
            for v, s in zip(row, self._specs, strict=True)
        ]
        self._lines.append(",".join(cells) + "\n")
        self.rows += 1
        self.flush_if_due()

    def flush_if_due(self) -> bool:
        """Flush if the last flush is at least `flush_interval_s` old; whether it flushed."""
        if self._clock() - self._last_flush_s >= self.flush_interval_s:
            self.flush()
            return True
        return False

    def flush(self) -> None:
        """Hand every buffered line to the OS now (one write, whole lines), then fsync if asked."""
        self._last_flush_s = self._clock()
        if not self._lines:
            return
        data = "".join(self._lines).encode("utf-8")
        self._lines.clear()
        self._file.write(data)
        self._file.flush()
        if self._fsync_error is not None:
            raise self._fsync_error
        if self._thread is not None:
            self._fsync_wanted.set()

    def close(self) -> None:
        """Flush the remaining lines (and fsync if enabled) and close the file; idempotent."""
        if self._file.closed:
            return
        try:
            self.flush()
        finally:
            self._stop_fsync_thread()
            try:
                if self._fsync:
                    os.fsync(self._file.fileno())
            finally:
                self._file.close()

    def __enter__(self) -> IncrementalCsv:
        """Use as a context manager: closed (hence flushed) on exit."""
        return self

    def __exit__(self, *exc: object) -> None:
        """Close on any exit path."""
        self.close()

    def _stop_fsync_thread(self) -> None:
        """Let the background fsync thread finish and wait for it."""
        if self._thread is None:
            return
        self._closing = True
        self._fsync_wanted.set()
        self._thread.join()
        self._thread = None

    def _fsync_loop(self) -> None:
        """Background: fsync after each flush until closing; keep the first error for `flush`."""
        fd = self._file.fileno()
        while True:
            self._fsync_wanted.wait()
            self._fsync_wanted.clear()
            if self._closing:
                return
            try:
                os.fsync(fd)
            except OSError as exc:
                self._fsync_error = exc
                return
