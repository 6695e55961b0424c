"""Render the last fuzz run's report (.pytest_cache/d/fuzz/report.json) as Markdown:
every distinct finding per family with its issue-13 item, count, seeds and a
reproducer. FINDINGS.md's "Full list" section is this script's output.

    .venv/bin/python tests/fuzz/catalogue.py [REPORT] > list.md
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
ITEMS = {
    "crash": "1",
    "nan-ok": "1/4",
    "ok-refused": "1",
    "corrupt-accepted": "1",
    "traceback": "3",
    "traceback-text": "3",
    "exit2-format": "3",
    "nan-output": "4",
    "absurd-output": "4",
    "leak": "5",
    "stray-write": "5",
}


def clean(text: str, n: int) -> str:
    """At most n characters, control characters escaped, no Markdown table breaks."""
    text = "".join(c if c.isprintable() else repr(c)[1:-1] for c in str(text))
    text = text.replace("`", "'")
    return text if len(text) <= n else text[: n - 3] + "..."


def item(family: str, e: dict) -> str:
    if e["kind"] == "hang":
        return "1" if family == "fmu" else "2"
    return ITEMS.get(e["kind"], "-")


def reproducer(family: str, e: dict) -> str:
    seed = e["seeds"][0] if e["seeds"] else "?"
    if family == "fmu":
        return f"`pytest tests/fuzz -k fmu --fuzz-seed {seed} -s` (prints the calls)"
    return (
        f"`pytest tests/fuzz -k {family} --fuzz-seed {seed}`; by hand: "
        f"`python tests/fuzz/reproduce.py {family} {seed}`"
    )


def render(report: list[dict]) -> str:
    out = []
    for fam in report:
        family = fam["family"]
        rows = sorted(
            (e for e in fam["findings"] if e["kind"] != "python-warning"),
            key=lambda e: (item(family, e), e["kind"], -e["count"], e["key"]),
        )
        notes = [e for e in fam["findings"] if e["kind"] == "python-warning"]
        out.append(f"### {family}: {fam['cases']} cases, {len(rows)} distinct findings\n")
        for i, e in enumerate(rows, 1):
            seeds = ", ".join(str(s) for s in e["seeds"][:6])
            out.append(
                f"{i}. **[{e['kind']}]** {clean(e['key'], 200)}  \n"
                f"   item {item(family, e)}; {e['count']} case(s); seeds {seeds}  \n"
                f"   e.g. {clean(e['desc'], 220)}  \n"
                f"   → {clean(e['detail'], 260)}  \n"
                f"   reproduce: {reproducer(family, e)}"
            )
        if notes:
            out.append(
                "\nPython warnings printed on stderr (not failures): "
                + "; ".join(sorted({clean(n["key"].split(": ", 1)[1], 80) for n in notes})[:12])
            )
        out.append("")
    return "\n".join(out)


def main(argv: list[str]) -> int:
    path = Path(argv[0]) if argv else ROOT / ".pytest_cache" / "d" / "fuzz" / "report.json"
    print(render(json.loads(path.read_text())))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
