"""Named layouts of packed vectors: each part of a Drake state or port vector is declared once,
by name and size, and every reader slices it by that name instead of by numeric offsets."""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np


class VectorLayout:
    """The parts of one packed vector, in order: `LAYOUT.part` is the part's slice,
    `LAYOUT.size` the vector's length.

    >>> tracking = VectorLayout("tracking", ref=4, err=4)
    >>> tracking.err, tracking.size
    (slice(4, 8, None), 8)
    """

    def __init__(self, name: str, **sizes: int):
        self.name = name
        self._slices: dict[str, slice] = {}
        start = 0
        for part, size in sizes.items():
            if size < 0:
                raise ValueError(f"layout {name}: part {part!r} has a negative size {size}")
            if hasattr(type(self), part) or part in ("name", "size"):
                raise ValueError(f"layout {name}: part name {part!r} is reserved")
            self._slices[part] = slice(start, start + size)
            start += size
        self.size = start
        # Plain attributes, so `LAYOUT.part` costs what any attribute does (read every tick).
        self.__dict__.update(self._slices)

    def __getattr__(self, part: str) -> slice:
        """Only reached for a part the layout does not have."""
        raise AttributeError(f"layout {self.__dict__.get('name')!r} has no part {part!r} "
                             f"(parts: {', '.join(self.__dict__.get('_slices', {}))})")

    @property
    def parts(self) -> Mapping[str, slice]:
        """Every part's slice, in order."""
        return dict(self._slices)

    def span(self, part: str) -> tuple[int, int]:
        """The part's (start, stop) as plain ints, for compiled code that freezes them."""
        where = getattr(self, part)
        return where.start, where.stop

    def index(self, part: str) -> int:
        """The position of a one-element part (for scalars such as a cycle counter)."""
        where = getattr(self, part)
        if where.stop - where.start != 1:
            raise ValueError(f"layout {self.name!r}: part {part!r} has "
                             f"{where.stop - where.start} elements, not one")
        return where.start

    def pack(self, **values: float | np.ndarray) -> np.ndarray:
        """A vector of this layout: the named parts set (scalars broadcast), the rest 0."""
        vector = np.zeros(self.size)
        for part, value in values.items():
            vector[getattr(self, part)] = value
        return vector

    def __repr__(self) -> str:
        parts = ", ".join(f"{p}={s.stop - s.start}" for p, s in self._slices.items())
        return f"VectorLayout({self.name!r}, {parts})"
