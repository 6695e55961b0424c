"""Family "logs": mutated plant logs and column maps through ``cstsim replay`` and ``fit``.

The base is a 111-row slice of the shipped synthetic site log around its first
engagement (idle running, pressure rise, lockup), so that an unmutated case replays
in about 0.1 s.
"""

from __future__ import annotations

import io
import random

import doors
import harness
import mutate as mu
from harness import Case

FAMILY = "logs"
COUNT = 1000
FIT_SHARE = 0.10
# one case in DRAW_EVERY draws its figures, one in FIGURES_EVERY builds them (their
# axes and lines, with matplotlib's checks of the data) without drawing; the others
# plot on stand-ins (a figure costs more than the rest of a case)
DRAW_EVERY = 500
FIGURES_EVERY = 50

_LOG = (doors.data_dir("logs") / "site-log-synthetic.csv").read_text().splitlines()
MAP = (doors.data_dir("logs") / "site-log-synthetic.map.toml").read_bytes()
COMMENT = _LOG[0]
HEADER = _LOG[1].split(",")
ROWS = [r.split(",") for r in _LOG[2:] if 262 <= float(r.split(",")[0]) <= 372]
COLS = {name: i for i, name in enumerate(HEADER)}

CELLS = [
    ("huge-cell", "1e308"),
    ("huge-cell", "-1e308"),
    ("nan-cell", "NaN"),
    ("nan-cell", "nan"),
    ("empty-cell", ""),
    ("inf-cell", "inf"),
    ("inf-cell", "-inf"),
    ("inf-cell", "1e999"),
    ("long-cell", "1" * 131_072),
    ("long-cell", "x" * 131_072),
    ("long-cell", "1." + "0" * 5000),
    ("decimal-comma", "1,5"),
    ("junk-cell", "\x00\x7f"),
    ("hex-cell", "0x1F"),
    ("blank-cell", "  "),
    ("quoted-cell", '"1"'),
    ("spaced-cell", "1 000"),
    ("unicode-minus", "\u22121"),
    ("word-cell", "TRUE"),
    ("tiny-cell", "1e-320"),
    ("signed-cell", "-0"),
    ("signed-cell", "+5"),
    ("junk-cell", "."),
    ("junk-cell", "-"),
    ("junk-cell", "1e"),
    ("na-cell", "N/A"),
    ("na-cell", "null"),
    ("junk-cell", "#"),
    ("quote-cell", '"'),
    ("quote-cell", "'"),
    ("huge-cell", "1e300"),
    ("neg-cell", "-5"),
    ("huge-cell", "9" * 400),
    ("unit-cell", "5 bar"),
]


def _f(text: str) -> float:
    """The cell as a number (0 where an earlier mutation made it something else)."""
    try:
        return float(text)
    except ValueError:
        return 0.0


def _cell_mutation(rng, rows):
    i = rng.randrange(len(rows))
    j = rng.randrange(len(rows[i]))
    cls, v = rng.choice(CELLS)
    rows[i][j] = v
    name = HEADER[j] if j < len(HEADER) else f"field {j + 1}"
    return f"{cls}@{name}", f"row {i + 3} {name} = {v[:20]!r}{'...' if len(v) > 20 else ''}"


def _column_mutation(rng, rows):  # noqa: C901 (one branch per mutation class)
    for row in rows:  # rows an earlier mutation cut short get their fields back
        row.extend(["0"] * (len(HEADER) - len(row)))
    j = rng.randrange(1, len(HEADER))
    name = HEADER[j]
    r = rng.randrange(8)
    if r == 0:
        v = rows[rng.randrange(len(rows))][j]
        for row in rows:
            row[j] = v
        return f"constant@{name}", f"{name} constant {v}"
    if r == 1:
        f = rng.choice([1e300, 1e-300, 1e17, -1])
        for row in rows:
            row[j] = repr(_f(row[j]) * f)
        return f"scaled@{name}", f"{name} times {f:g}"
    if r == 2:
        v = rng.choice(["", "NaN"])
        for row in rows:
            row[j] = v
        return f"no-values@{name}", f"{name} all {v!r}"
    if r == 3:
        a = rng.randrange(len(rows))
        b = min(len(rows), a + rng.choice([5, 12, 40]))
        for row in rows[a:b]:
            row[j] = ""
        return f"nan-run@{name}", f"{name} empty rows {a + 3}..{b + 2}"
    if r == 4:
        for row in rows:
            row[COLS["T_oil"]] = "1e300"
        return "oil-1e300", "T_oil = 1e300 everywhere"
    if r == 5:
        for row in rows:
            row[COLS["p_clutch"]] = "0"
        return "no-pressure", "p_clutch = 0 everywhere"
    if r == 6:
        for row in rows:
            row[COLS["P_in"]] = rng.choice(["1e308", "-1e308"])
        return "power-1e308", "P_in = +-1e308 everywhere"
    for row in rows:
        row[j] = str(rng.choice([0, 1, 1e5]))
    return f"constant@{name}", f"{name} constant"


def _time_mutation(rng, rows):  # noqa: C901 (one branch per mutation class)
    if not rows:
        return "no-rows", "no rows"
    r = rng.randrange(12)
    n = len(rows)
    if r == 0:
        i = rng.randrange(1, n)
        rows[i][0] = rows[i - 1][0]
        return "repeated-time", f"time of row {i + 3} repeated"
    if r == 1:
        i = rng.randrange(1, n)
        rows[i][0], rows[i - 1][0] = rows[i - 1][0], rows[i][0]
        return "time-backwards", f"times of rows {i + 2} and {i + 3} swapped"
    if r == 2:
        i = rng.randrange(n)
        for _ in range(rng.choice([1, 3])):
            rows.insert(i, list(rows[i]))
        return "duplicated-rows", f"row {i + 3} duplicated"
    if r == 3:
        off = rng.choice([1e17, -1e17, 1e15, 1e300])
        for row in rows:
            row[0] = repr(_f(row[0]) + off)
        return "time-offset", f"times + {off:g} s"
    if r == 4:
        for row in rows:
            row[0] = repr(_f(row[0]) * 1000)
        return "time-ms", "times in ms (map says s)"
    if r == 5:
        rows.reverse()
        return "time-reversed", "rows reversed"
    if r == 6:
        for row in rows:
            row[0] = "5"
        return "time-constant", "every time 5"
    if r == 7:
        for k, row in enumerate(rows):
            row[0] = f"2024-03-01T10:{k // 60:02d}:{k % 60:02d}"
        return "timestamps", "ISO timestamps"
    if r == 8:
        for k, row in enumerate(rows):
            row[0] = rng.choice([f"01.03.2024 06:{k // 60:02d}:{k % 60:02d}", f"06:{k:02d}"])
        return "dates-other", "day-first dates / clock times"
    if r == 9:
        a = rng.randrange(n // 2)
        del rows[a : a + rng.choice([10, 40])]
        return "time-gap", f"rows from {a + 3} removed (a gap)"
    if r == 10:
        for row in rows:
            row[0] = repr(_f(row[0]) * rng.choice([1e-9, 1e9]))
        return "time-scaled", "times scaled"
    i = rng.randrange(n)
    rows[i][0] = rng.choice(["", "NaN", "inf", "x"])
    return "bad-time-cell", f"time of row {i + 3} = {rows[i][0]!r}"


def _text(header, rows, sep=",", comment=True) -> str:
    lines = ([COMMENT] if comment else []) + [sep.join(header)] + [sep.join(r) for r in rows]
    return "\n".join(lines) + "\n"


def _structure_mutation(rng, header, rows) -> tuple[str, str, bytes | None]:  # noqa: C901 (one branch per mutation class)
    """(class, description, whole-file bytes or None to keep building from rows)."""
    r = rng.randrange(16)
    if r == 0:
        i = rng.randrange(len(rows))
        rows[i] = rows[i][: rng.randrange(1, len(header))]
        return "short-row", f"row {i + 3} truncated", None
    if r == 1:
        text = _text(header, rows)
        return (
            "cut-last-line",
            "file cut mid-line",
            text[: len(text) - rng.randrange(2, 12)].encode(),
        )
    if r == 2:
        i = rng.randrange(len(rows))
        rows[i] = rows[i] + ["1"]
        return "extra-field", f"row {i + 3} one field more", None
    if r == 3:
        j = rng.randrange(len(header))
        header[j] = header[j] + "_x"
        return "renamed-column", f"column {header[j]}", None
    if r == 4:
        j = rng.randrange(1, len(header))
        header[j] = header[0]
        return "duplicate-column", "two columns of the same name", None
    if r == 5:
        return "empty-file", "empty", b""
    if r == 6:
        return "header-only", "header, no rows", (COMMENT + "\n" + ",".join(header) + "\n").encode()
    if r == 7:
        return "comments-only", "comments only", b"# a\n# b\n"
    if r == 8:
        sep = rng.choice([";", "\t", "|"])
        conv = [[c.replace(".", ",") for c in row] for row in rows]
        if rng.random() < 0.3:
            conv[rng.randrange(len(conv))][1] = "1.250"  # ambiguous with decimal commas
        return (
            f"delimiter-{sep!r}",
            f"delimiter {sep!r} with decimal commas",
            _text(header, conv, sep).encode(),
        )
    if r == 9:
        i = rng.randrange(len(rows))
        rows[i][1] = '"1' + "\n" + rows[i][1]
        return "quote-over-line", f"quoted field over a line end at row {i + 3}", None
    if r == 10:
        data = _text(header, rows).encode()
        cls, data = mu.byte_mutation(rng, data)
        return f"bytes-{cls}", f"bytes: {cls}", data
    if r == 11:
        return "binary-log", "random bytes", bytes(rng.randrange(256) for _ in range(3000))
    if r == 12:
        sel = rows[:: rng.choice([10, 40])] or rows[:1]
        return "few-rows", f"{len(sel)} rows", _text(header, sel).encode()
    if r == 13:
        return "one-row", "one row", _text(header, rows[:1]).encode()
    if r == 14:
        text = _text(header, rows).replace(",", ", ")
        return "spaces", "blanks after commas", text.encode()
    lines = _text(header, rows).split("\n")
    k = rng.randrange(2, len(lines) - 1)
    lines[k] = lines[k].replace(",", ";")
    return "mixed-delimiters", f"line {k + 1} separated by ';'", "\n".join(lines).encode()


MAP_MUTATIONS = [
    ("map-binary", None),
    ("map-cp1252", None),
    ("map-unit", ('unit = "s"', 'unit = "kg"')),
    ("map-unit", ('unit = "s"', 'unit = "ms"')),
    ("map-unit", ('unit = "s"', 'unit = "1 m)"')),
    ("map-unit", ('unit = "degC"', 'unit = "1/min"')),
    ("map-unit", ('unit = "degC"', 'unit = "K/0"')),
    ("map-nominal", ('"800000 W"', '"0 W"')),
    ("map-nominal", ('"800000 W"', '"nan W"')),
    ("map-nominal", ('"800000 W"', '"-800000 W"')),
    ("map-nominal", ('"800000 W"', '"1e308 W"')),
    ("map-nominal", ('"800000 W"', "1e400")),
    ("map-nominal", ('"156.0324351 rad/s"', '"1490 1/min"')),
    ("map-nominal", ('"6900000 Pa"', '"69 bar)"')),
    ("map-column", ('column = "P_in"', 'column = "P_inn"')),
    ("map-column", ('column = "P_in"', "column = 5")),
    ("map-column", ('column = "time_s"', 'column = ""')),
    ("map-spec", ('time = { column = "time_s", unit = "s" }', 'time = "time_s"')),
    ("map-spec", ('time = { column = "time_s", unit = "s" }', 'time = ["time_s"]')),
    ("map-spec", ('time = { column = "time_s", unit = "s" }', "time = 5")),
    ("map-extra", ("[log]", '[log]\nbogus = "x"')),
    ("map-offset", ('unit = "degC" }', 'unit = "degC", offset = "1e308 K" }')),
    ("map-offset", ('unit = "degC" }', 'unit = "degC", offset = "nan K" }')),
    ("map-repair", ("[log]", '[repair]\nmax_gap = "0 s"\n\n[log]')),
    ("map-repair", ("[log]", '[repair]\nmax_gap = "-1 s"\nmax_nan_run = "nan s"\n\n[log]')),
    ("map-repair", ("[log]", '[repair]\nmax_nan_run = "1e308 s"\n\n[log]')),
    ("map-repair", ("[log]", '[repair]\nmax_gap = "1 (s"\n\n[log]')),
    ("map-empty", None),
    ("map-garbage", None),
    ("map-no-log", ("[log]", "[logs]")),
    ("map-missing-signal", ('oil_temperature = { column = "T_oil", unit = "degC" }', "")),
    (
        "map-missing-signal",
        ('clutch_pressure = { column = "p_clutch", nominal = "6900000 Pa" }', ""),
    ),
]


def _map_mutation(rng) -> tuple[str, bytes]:
    cls, edit = rng.choice(MAP_MUTATIONS)
    text = MAP.decode()
    if cls == "map-binary":
        return cls, bytes(rng.randrange(256) for _ in range(rng.choice([16, 600])))
    if cls == "map-cp1252":
        return cls, text.replace('unit = "degC"', 'unit = "\u00b0C"').encode("cp1252")
    if cls == "map-empty":
        return cls, b""
    if cls == "map-garbage":
        return cls, b"[log\ntime = {"
    return cls, text.replace(edit[0], edit[1], 1).encode()


def _parquet(header, rows, rng) -> tuple[str, bytes]:
    import numpy as np
    import pyarrow as pa
    import pyarrow.parquet as pq

    cols = {}
    for j, name in enumerate(header):
        vals = []
        for row in rows:
            try:
                vals.append(float(row[j]))
            except (ValueError, IndexError):
                vals.append(np.nan)
        cols[name] = np.array(vals)
    r = rng.randrange(4)
    cls = "parquet"
    if r == 0:
        cols[header[rng.randrange(1, len(header))]][rng.randrange(len(rows))] = rng.choice(
            [np.nan, np.inf, -np.inf, 1e308]
        )
        cls = "parquet-nonfinite"
    elif r == 1:
        cols[header[1]] = np.array([str(x) for x in cols[header[1]]], dtype=object)
        cls = "parquet-strings"
    elif r == 2:
        cols[header[0]] = np.array(
            np.datetime64("2024-03-01T10:00:00") + (cols[header[0]] * 1e3).astype("timedelta64[ms]")
        )
        cls = "parquet-datetime"
    buf = io.BytesIO()
    pq.write_table(pa.table(cols), buf)
    return cls, buf.getvalue()


def _hostile_number(rng) -> str:
    return rng.choice(
        ["nan", "inf", "-inf", "1e308", "-1e308", "0", "-1", "1e-300", "1e9", "5", "-0"]
    )


def make(seed: int) -> Case:
    rng = random.Random(f"logs-{seed}")
    header = list(HEADER)
    rows = [list(r) for r in ROWS]
    classes, descs = [], []
    whole: bytes | None = None
    map_bytes = MAP
    for _ in range(rng.choice([1, 1, 1, 2, 2, 3])):
        r = rng.random()
        if r < 0.40:
            c, d = _cell_mutation(rng, rows)
        elif r < 0.52:
            c, d = _column_mutation(rng, rows)
        elif r < 0.70:
            c, d = _time_mutation(rng, rows)
        elif r < 0.85:
            c, d, data = _structure_mutation(rng, header, rows)
            whole = data if data is not None else whole
        else:
            c, map_bytes = _map_mutation(rng)
            d = c
        classes.append(c)
        descs.append(d)
    files = {}
    log_name = "log.csv"
    if whole is None and rng.random() < 0.05:
        c, data = _parquet(header, rows, rng)
        classes.append(c)
        descs.append(c)
        log_name = "log.parquet"
        whole = data
    files[log_name] = whole if whole is not None else _text(header, rows).encode()
    map_name = log_name.rsplit(".", 1)[0] + ".map.toml"
    files[map_name] = map_bytes
    fit = rng.random() < FIT_SHARE
    argv = ["fit" if fit else "replay", f"{{d}}/{log_name}", "--out", "{d}/out"]
    if rng.random() < 0.8:
        argv += ["--map", f"{{d}}/{map_name}"]
    if fit:
        argv += ["--free", rng.choice(["F_spring", "F_spring", "C2", "F_spring,C2"])]
        if rng.random() < 0.5:
            argv.append("--onset")
    if rng.random() < 0.12:
        opt = rng.choice(["--tau-comp", "--idle-window", "--pressure-threshold"])
        v = _hostile_number(rng)
        argv += [f"{opt}={v}"]
        classes.append(f"{opt}={v}")
        descs.append(f"{opt} {v}")
    if rng.random() < 0.05:
        argv += ["--derivative", "smooth"]
    if seed % DRAW_EVERY == 0:
        plot, timeout = "draw", harness.PLOT_TIMEOUT
    elif seed % FIGURES_EVERY == 0:
        plot, timeout = "figures", harness.PLOT_TIMEOUT
    else:
        plot, timeout = "fake", harness.CASE_TIMEOUT
    return Case(
        FAMILY,
        seed,
        argv,
        "; ".join(descs),
        kind="+".join(classes),
        files=files,
        plot=plot,
        timeout=timeout,
    )
