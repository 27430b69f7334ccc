"""Line numbers of TOML keys, so a validation error can point at the line of its field.

``tomllib`` keeps no positions; this scanner follows table headers (``[a.b]``,
``[[a]]`` with per-array counters) and ``key =`` lines, which covers study files as people
write them. A field inside an inline table or array is reported at its key's line.
"""

from __future__ import annotations

import re

_HEADER = re.compile(r"^\s*(\[\[?)\s*([A-Za-z0-9_.\-\" ]+?)\s*\]\]?\s*(#.*)?$")
_KEY = re.compile(r"^\s*([A-Za-z0-9_\-\"]+(?:\s*\.\s*[A-Za-z0-9_\-\"]+)*)\s*=")

Path = tuple[str | int, ...]


def _parts(dotted: str) -> list[str]:
    return [p.strip().strip('"') for p in dotted.split(".")]


def key_lines(text: str) -> dict[Path, int]:
    """``path -> 1-based line`` for every table header and ``key =`` line of ``text``."""
    lines: dict[Path, int] = {}
    counters: dict[Path, int] = {}
    table: Path = ()
    in_multiline = False
    for number, line in enumerate(text.splitlines(), start=1):
        opens = line.count('"""') % 2 == 1 or line.count("'''") % 2 == 1
        if in_multiline:  # inside a multi-line string: no keys here
            in_multiline = not opens
            continue
        in_multiline = opens
        header = _HEADER.match(line)
        if header:
            base: Path = tuple(_parts(header.group(2)))
            if header.group(1) == "[[":
                index = counters.get(base, -1) + 1
                counters[base] = index
                lines.setdefault(base, number)  # the array as a whole: its first table
                table = (*base, index)
            else:
                table = base
            lines.setdefault(table, number)
            continue
        key = _KEY.match(line)
        if key:
            lines.setdefault((*table, *_parts(key.group(1))), number)
    return lines


def line_of(lines: dict[Path, int], loc: Path) -> int | None:
    """The line of the longest prefix of ``loc`` found in ``lines`` (``None``: none found)."""
    for end in range(len(loc), 0, -1):
        found = lines.get(tuple(loc[:end]))
        if found is not None:
            return found
    return None
