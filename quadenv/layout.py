"""Packed-array layouts, declared once.

The env kernel passes its per-env and configuration data as a few packed arrays (one argument
each, which is what keeps a kernel call cheap). A :class:`Layout` declares the fields of one such
array, in order, with their sizes and meanings; the offsets, the total size, slices for Python and
the constants that compiled code indexes with all follow from the declaration:

    ROW = Layout("fbuf", (("state", 12, "the physical state"), ("rotor", 4, "rotor speeds")))
    ROW.at.rotor      # 12: the field's offset, a constant in compiled code (a namedtuple global)
    ROW.slice("rotor")  # slice(12, 16)
    ROW.size          # 16

A layout may start where another ends (``start=``): a task's own fields follow the kernel's in
the same row. Fields are laid out one after the other, so they cannot overlap; ``tests/
test_layout.py`` checks every layout of the package and that the kernel writes every field.
"""

from __future__ import annotations

from collections import namedtuple
from collections.abc import Iterable


class Layout:
    """The fields of a packed array: (name, size, description) in order, from ``start`` on."""

    def __init__(self, array: str, fields: Iterable[tuple[str, int, str]], start: int = 0) -> None:
        fields = tuple(fields)
        names = [name for name, _, _ in fields]
        if len(set(names)) != len(names):
            raise ValueError(f"layout {array!r} declares a field twice: {names}")
        offsets, sizes, at = {}, {}, start
        for name, size, _ in fields:
            if not isinstance(size, int) or size < 0:
                raise ValueError(f"layout {array!r}: field {name!r} has size {size!r}")
            offsets[name], sizes[name] = at, size
            at += size
        self.array = array
        self.fields = fields
        self.start = start
        self.size = at  # where the layout ends: the array's length if nothing follows
        self.offsets = offsets
        self.sizes = sizes
        self.at = namedtuple(f"{array}_offsets", names)(*offsets.values()) if names else ()

    def slice(self, name: str) -> slice:
        """The field's slice of the array."""
        return slice(self.offsets[name], self.offsets[name] + self.sizes[name])

    def names(self) -> tuple[str, ...]:
        return tuple(self.offsets)

    def spans(self) -> list[tuple[str, int, int]]:
        """(name, first, end) of every field, in order."""
        return [
            (name, self.offsets[name], self.offsets[name] + self.sizes[name]) for name in self.offsets
        ]

    def __repr__(self) -> str:
        inner = ", ".join(f"{n}[{a}:{b}]" for n, a, b in self.spans())
        return f"Layout({self.array!r}: {inner})"
