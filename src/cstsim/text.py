"""Words and numbers for people: suggestions, short lists, numbers in messages,
Markdown tables.  Every module that writes a message or a report uses these, so
that cstsim speaks one way everywhere."""

from __future__ import annotations

import difflib
import math
from collections.abc import Iterable

SHOWN = 5  # items listed in a message before "and N more"


def suggest(word: str, choices: Iterable[str]) -> str:
    """`` (did you mean 'x'?)`` for the closest of ``choices``, or an empty string."""
    close = difflib.get_close_matches(word, list(choices), n=1, cutoff=0.6)
    return f" (did you mean {close[0]!r}?)" if close else ""


def number(x: float) -> str:
    """A number for messages: 6 significant digits, but whole numbers and ms kept when
    large."""
    if not math.isfinite(x):
        return str(x)
    if abs(x) < 1000:
        return f"{x:.6g}"
    return f"{round(x, 3):.12g}"


def more(items: list[str], what: str = "") -> str:
    """The first :data:`SHOWN` items, comma-separated, and how many more there are."""
    text = ", ".join(items[:SHOWN])
    if len(items) > SHOWN:
        text += f" and {len(items) - SHOWN} more{what}"
    return text


def markdown_table(header: list[str], rows: Iterable[Iterable[object]]) -> str:
    """A Markdown table; floats with 4 significant digits."""
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    for row in rows:
        cells = [cell(v) for v in row]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def frame_markdown(table, index: bool = False) -> str:
    """A pandas DataFrame as a Markdown table (with its index as the first column if
    ``index``)."""
    t = table.reset_index() if index else table
    header = [str(c) if str(c) != "index" else "" for c in t.columns]
    return markdown_table(header, (list(row) for _, row in t.iterrows()))


def cell(v: object) -> str:
    """One value of a table for people: floats with 4 significant digits; a missing
    value (NaN, such as the lockup time of runs that never lock) an empty cell."""
    if isinstance(v, float) or type(v).__name__ in {"float64", "float32", "float16"}:
        return f"{v:.4g}" if v == v else ""
    return str(v)


def count(n: int, word: str) -> str:
    """``1 run``, ``3 runs``: a number and its noun (plural by an s)."""
    return f"{n} {word}{'' if n == 1 else 's'}"
