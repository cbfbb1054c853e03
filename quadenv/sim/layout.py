"""Packed-array layouts, declared once.

The env kernel passes its per-env and configuration data as a few packed arrays (one argument
each, which is what keeps a kernel call cheap). A :class:`Layout` declares the fields of one such
array, in order, with their sizes and meanings; the offsets, the total size, slices for Python and
the constants that compiled code indexes with all follow from the declaration:

    ROW = Layout("fbuf", (("state", 12, "the physical state"), ("rotor", 4, "rotor speeds")))
    ROW.at.rotor      # 12: the field's offset, a constant in compiled code (a namedtuple global)
    ROW.slice("rotor")  # slice(12, 16)
    ROW.size          # 16

A field of several named components declares their names instead of a size, and its ``at``
entry is then a namedtuple of their offsets, which compiled code reads by name as well:

    CONFIG = Layout("fconf", (("weights", ("alive", "crash"), "the reward weights"),))
    CONFIG.at.weights.crash   # 1
    CONFIG.offsets["weights"], CONFIG.slice("weights")   # 0, slice(0, 2)

A layout may start where another ends (``start=``): a task's own fields follow the kernel's in
the same row. Fields are laid out one after the other, so they cannot overlap; ``tests/
test_layout.py`` checks every layout of the package and that the kernel writes every field.
"""

from __future__ import annotations

from collections import namedtuple
from collections.abc import Iterable


class Layout:
    """The fields of a packed array: (name, size or component names, description) in order, from
    ``start`` on."""

    def __init__(
        self, array: str, fields: Iterable[tuple[str, int | tuple[str, ...], str]], start: int = 0
    ) -> None:
        fields = tuple(fields)
        names = [name for name, _, _ in fields]
        if len(set(names)) != len(names):
            raise ValueError(f"layout {array!r} declares a field twice: {names}")
        offsets, sizes, entries, at = {}, {}, {}, start
        for name, size, _ in fields:
            components = None
            if isinstance(size, (tuple, list)):
                components = tuple(size)
                named = all(isinstance(c, str) and c.isidentifier() for c in components)
                if not components or not named:
                    raise ValueError(f"layout {array!r}: field {name!r} has components {size!r}")
                size = len(components)
            if isinstance(size, bool) or not isinstance(size, int) or size < 0:
                raise ValueError(f"layout {array!r}: field {name!r} has size {size!r}")
            offsets[name], sizes[name] = at, size
            entries[name] = at
            if components is not None:
                parts = namedtuple(f"{array}_{name}_offsets", components)
                entries[name] = parts(*range(at, at + size))
            at += size
        self.array = array
        self.fields = fields
        self.start = start
        self.size = at  # where the layout ends: the array's length if nothing follows
        self.offsets = offsets  # name -> the field's first offset
        self.sizes = sizes
        self.at = namedtuple(f"{array}_offsets", names)(*entries.values()) if names else ()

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
