"""Building blocks of the mutators: a small TOML writer and pools of hostile values.

Every pool entry carries a class label (``"garbage-unit"``, ``"huge-number"``...):
the label goes into a case's ``kind``, so that hangs are grouped by what caused them.
"""

from __future__ import annotations

import datetime as dt
import json
import math
import random
import re

# -- TOML writer -----------------------------------------------------------------------


class Raw(str):
    """Text written into the TOML file as it is (for values no writer would produce)."""


BARE = re.compile(r"^[A-Za-z0-9_-]+$")


def key(k: str) -> str:
    return k if BARE.match(k) else json.dumps(k, ensure_ascii=False)


def value(v) -> str:
    if isinstance(v, Raw):
        return str(v)
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if math.isnan(v):
            return "nan"
        if math.isinf(v):
            return "inf" if v > 0 else "-inf"
        return repr(v)
    if isinstance(v, str):
        return json.dumps(v, ensure_ascii=False)
    if isinstance(v, (dt.datetime, dt.date, dt.time)):
        return v.isoformat()
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(value(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{" + ", ".join(f"{key(k)} = {value(x)}" for k, x in v.items()) + "}"
    raise TypeError(type(v))


def dumps(doc: dict) -> str:
    """TOML text of ``doc``: top-level values, then [tables] (nested as [a.b]) and
    [[arrays of tables]] for lists of dicts at table level."""
    out: list[str] = []

    def table(d: dict, prefix: list[str]) -> None:
        simple = {
            k: v
            for k, v in d.items()
            if not (isinstance(v, dict) and not isinstance(v, Inline))
            and not (
                isinstance(v, list)
                and v
                and all(isinstance(x, dict) for x in v)
                and not isinstance(v, InlineList)
            )
        }
        for k, v in simple.items():
            out.append(f"{key(k)} = {value(v)}")
        for k, v in d.items():
            if k in simple:
                continue
            path = [*prefix, k]
            if isinstance(v, dict):
                out.append("")
                out.append("[" + ".".join(key(p) for p in path) + "]")
                table(v, path)
            else:
                for item in v:
                    out.append("")
                    out.append("[[" + ".".join(key(p) for p in path) + "]]")
                    table(item, path)

    table(doc, [])
    return "\n".join(out).lstrip("\n") + "\n"


class Inline(dict):
    """A dict written as an inline table."""


class InlineList(list):
    """A list of dicts written inline ([{...}, {...}])."""


# -- value pools -------------------------------------------------------------------------

WRONG_UNITS = [
    "kg",
    "bar",
    "rpm",
    "degC",
    "N*m",
    "s",
    "m",
    "W",
    "J",
    "kN",
    "1/K",
    "m^2/s",
    "K",
    "mm",
    "%",
    "Hz",
    "1/min",
    "kg*m^2",
    "psi",
    "lbf",
    "ft",
    "degF",
    "kelvin",
    "rad/s",
    "rev/s",
    "dimensionless",
    "N",
    "Pa",
    "kg/m^3",
    "W/m^2/K",
    "J/kg/K",
    "bar*s/rad",
    "N*m*s",
    "h",
]

GARBAGE_UNITS = [
    "m)",
    "(m",
    "kN/0",
    "m**",
    "m^",
    "kN/(0)",
    "m/0",
    "0/0",
    "m+",
    "m*(",
    "[m]",
    "m;",
    "__class__",
    "_",
    "m.m",
    "e",
    "~",
    "m m m",
    "m**m",
    "m**1e999",
    "m**-1e999",
    "m**(1/0)",
    "kN/m/",
    "m^2^3",
    "2**1000",
    "1e308*1e308",
    "m**99999",
    "exp(1)",
    "import os",
    "kN)",
    "((((m))))",
    "deg C",
    "degree_Celsius",
    "delta_degC",
    "kelvin/second",
    "m\\",
    "'m'",
    '"m"',
    "kN\u00b7m",
    "\u00b5m",
    "\u00b0C",
    "\u2103",
    "m\t",
    "N m",
    "N.m",
    "m//m",
    "m%",
    "m@m",
    "m!",
    "m,",
    "1",
    "-",
    "m-1",
    "bar bar",
    "0",
    "nan",
    "inf",
    "m**nan",
    "(m))",
    "m**0.5",
    "m**-0.5",
    "kN/0.0",
    "1/0 m",
    "m/(kN-kN)",
    "10**400 m",
    "m**2**2**2**2",
]


def long_unit(rng: random.Random) -> str:
    """A unit of hundreds to thousands of terms (a 10 000-letter name, rarely: pint
    takes seconds over it)."""
    if rng.random() < 0.08:
        return "m" * 10_000
    n = rng.choice([300, 2000, 5000])
    return rng.choice(
        [
            "*".join(["m"] * n),
            "/".join(["m"] * n),
            "(" * (n // 10) + "m" + ")" * (n // 10),
            "m" * min(n, 2000),
            " ".join(["kN"] * n),
            "**".join(["m"] * min(n, 500)),
        ]
    )


NUMBERS = [
    ("zero", 0),
    ("zero", 0.0),
    ("zero", -0.0),
    ("negative", -1),
    ("negative", -1.5e3),
    ("huge-number", 1e308),
    ("huge-number", -1e308),
    ("tiny-number", 1e-308),
    ("tiny-number", 5e-324),
    ("huge-number", 1e300),
    ("tiny-number", 1e-300),
    ("tiny-number", 1e-7),
    ("huge-number", 1e20),
    ("huge-number", -1e20),
    ("huge-number", 1e9),
    ("huge-int", 2**63 - 1),
    ("huge-int", -(2**63)),
    ("huge-int", 10**400),
    ("nan", math.nan),
    ("inf", math.inf),
    ("inf", -math.inf),
    ("number", 1),
    ("number", 3.5),
    ("number", 0.5),
    ("number", 100),
    ("number", 12345.678),
]

NUMBER_STRINGS = [
    ("nan", "nan"),
    ("inf", "inf"),
    ("inf", "-inf"),
    ("inf", "1e999"),
    ("nan", "NaN m"),
    ("inf", "1e999 m"),
    ("inf", "-1e999 m"),
    ("number", "+1 m"),
    ("number", ".5 m"),
    ("number", "1. m"),
    ("garbage", "1_000 m"),
    ("garbage", "0x10 m"),
    ("inf", "1e5000 m"),
    ("number", " 1 m "),
    ("garbage", "1m"),
    ("garbage", "1\u00a0m"),
    ("garbage", "\u22121 m"),
    ("garbage", "1,5 m"),
    ("huge-number", "1e308 m"),
    ("tiny-number", "1e-320 m"),
    ("garbage", "one m"),
    ("garbage", "1 2 m"),
    ("garbage", "1e m"),
    ("garbage", "--1 m"),
    ("huge-number", "1e300 kN"),
    ("tiny-number", "1e-300 s"),
    ("tiny-number", "1e-7 s"),
    ("huge-number", "1e20 rpm"),
    ("huge-number", "1e12 s"),
]

WRONG_TYPES = [
    ("bool", True),
    ("bool", False),
    ("list", [1, 2]),
    ("list", []),
    ("list", ["1 m"]),
    ("table", Inline({"a": 1})),
    ("table", Inline({})),
    ("date", dt.date(1979, 5, 27)),
    ("datetime", dt.datetime(1979, 5, 27, 7, 32)),
    ("time", dt.time(7, 32)),
    ("empty-string", ""),
    ("blank-string", " "),
    ("unit-only", "m"),
    ("long-string", "x" * 100_000),
    ("long-string", "1 " + "m" * 1000),
    ("control-chars", "1 m\u0000"),
    ("control-chars", "1\nm"),
    ("unicode", "\u4e00 m"),
    ("unicode", "1 \U0001f600"),
    ("path", "/etc/passwd"),
    ("path", "../../x"),
]

WORDS = [
    "",
    "Stick-Slip",
    "stick_slip",
    "switch ",
    "SWITCH",
    "x" * 300,
    "speed-source",
    "pi",
    "torque",
    "conveyor",
    "raw",
    "equivalent",
    "from-oil",
    "supply",
    "ambient",
    "none",
    "null",
    "gearbox",
    "prescribed-slip",
    "stick-slip\u0000",
    "\u00e9quivalent",
]


def pick_value(rng: random.Random, base_value=None) -> tuple[str, object]:
    """(class, value): a hostile or odd replacement for a parameter value."""
    r = rng.random()
    num = None
    if isinstance(base_value, str):
        m = re.match(r"^\s*([-+]?[\d.eE+-]+)\s*(.*)$", base_value)
        if m:
            num = m.group(1)
    if isinstance(base_value, (int, float)) and not isinstance(base_value, bool):
        num = repr(base_value)
    num = num or rng.choice(["1", "0.5", "18", "69"])
    if r < 0.15:
        return "wrong-unit", f"{num} {rng.choice(WRONG_UNITS)}"
    if r < 0.32:
        return "garbage-unit", f"{num} {rng.choice(GARBAGE_UNITS)}"
    if r < 0.35:
        return "long-unit", f"{num} {long_unit(rng)}"
    if r < 0.58:
        return rng.choice(NUMBERS)
    if r < 0.72:
        c, v = rng.choice(NUMBER_STRINGS)
        # keep the parameter's own unit sometimes, so the number itself is the test
        if isinstance(base_value, str) and " " in base_value.strip() and rng.random() < 0.5:
            unit = base_value.strip().split(None, 1)[1]
            v = f"{v.split(' ')[0]} {unit}"
        return c, v
    if r < 0.88:
        return rng.choice(WRONG_TYPES)
    if r < 0.94:
        return "word", rng.choice(WORDS)
    scale = rng.choice([1e3, 1e6, 1e-3, -1, 1e12, 1e-12])
    try:
        x = float(num) * scale
    except ValueError:
        x = scale
    unit = ""
    if isinstance(base_value, str) and " " in base_value.strip():
        unit = " " + base_value.strip().split(None, 1)[1]
    return "scaled", f"{x!r}{unit}" if unit else x


# -- byte-level mutations --------------------------------------------------------------


def cp1252_degree(text: str) -> bytes:
    """The text saved in Windows-1252 with a degree sign, as a Windows editor writes it."""
    if "degC" in text:
        text = text.replace("degC", "\u00b0C", 1)
    else:
        text = "# oil at 40 \u00b0C\n" + text
    return text.encode("cp1252", errors="replace")


def byte_mutation(rng: random.Random, data: bytes) -> tuple[str, bytes]:
    r = rng.randrange(12)
    if r == 0:
        return "cp1252", cp1252_degree(data.decode("utf-8", errors="replace"))
    if r == 1:
        return "bom", b"\xef\xbb\xbf" + data
    if r == 2:
        return "utf16", data.decode("utf-8", errors="replace").encode("utf-16")
    if r == 3:
        i = rng.randrange(len(data) + 1)
        return "nul-byte", data[:i] + b"\x00" + data[i:]
    if r == 4:
        return "truncated", data[: rng.randrange(len(data) + 1)]
    if r == 5:
        i = rng.randrange(max(len(data), 1))
        return "byte-flip", data[:i] + bytes([rng.randrange(256)]) + data[i + 1 :]
    if r == 6:
        return "crlf", data.replace(b"\n", b"\r\n")
    if r == 7:
        return "binary", bytes(rng.randrange(256) for _ in range(rng.choice([0, 1, 64, 4096])))
    if r == 8:
        i = rng.randrange(len(data) + 1)
        junk = bytes(rng.randrange(128, 256) for _ in range(rng.randrange(1, 8)))
        return "invalid-utf8", data[:i] + junk + data[i:]
    if r == 9:
        return "latin1-comment", data + "# r\u00e9glage \u00b0\n".encode("latin-1")
    if r == 10:
        return "cr-only", data.replace(b"\n", b"\r")
    return "empty", b""


def deep_table(rng: random.Random, section: str) -> tuple[str, str]:
    """TOML text of a table nested deeply (header form or inline form)."""
    n = rng.choice([50, 500, 1500, 5000])
    if rng.random() < 0.5:
        return f"deep-header-{n}", f"\n[{section}.{'.'.join(['a'] * n)}]\nx = 1\n"
    return f"deep-inline-{n}", f"\n[{section}]\ndeep = {'{a = ' * n}1{'}' * n}\n"
