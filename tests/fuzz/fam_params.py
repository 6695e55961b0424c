"""Family "params": mutated parameter files through ``cstsim run`` (and ``params show``).

Each case starts from a shipped parameter set, applies one to three mutations
(values, units, types, keys, the [set] table, deep tables, bytes) and runs a short
scenario on it.
"""

from __future__ import annotations

import copy
import random
import tomllib

import doors
import harness
import mutate as mu
from harness import PLOT_TIMEOUT, Case

FAMILY = "params"
COUNT = 2000
PLOT_EVERY = 500  # cases that draw the overview figure; one in FIGURES_EVERY builds it
FIGURES_EVERY = 20

BASES = {p.stem: tomllib.loads(p.read_text()) for p in doors.shipped("params")}
# the scenarios each shipped set runs (cst-example: the drive; ivanovic2009: the rig)
SCENARIOS = {
    "cst-example": ["cst-start", "gear-ramp"],
    "cst-example-cooled": ["cst-start"],
    "belt-3km": ["belt-3km-start"],
    "ivanovic2009": ["thermal-step", "torque-step"],
}
# every shipped set runs some scenario: a new set must say which here
assert set(SCENARIOS) == set(BASES), sorted(set(BASES) ^ set(SCENARIOS))
HTC_GOOD = (doors.data_dir("htc") / "ivanovic2009-illustrative.csv").read_bytes()


def _keys(doc: dict) -> list[tuple[str, str]]:
    return [
        (s, k) for s, body in doc.items() if s != "set" and isinstance(body, dict) for k in body
    ]


def _table(doc: dict, name: str) -> dict:
    """doc[name] as a table (replacing what an earlier mutation put there)."""
    if not isinstance(doc.get(name), dict):
        doc[name] = {}
    return doc[name]


def _htc_file(rng: random.Random) -> tuple[str, bytes]:
    lines = HTC_GOOD.decode().splitlines()
    body = [ln for ln in lines if ln and not ln.startswith("#")]
    r = rng.randrange(9)
    if r == 0:
        return "htc-binary", bytes(rng.randrange(256) for _ in range(200))
    if r == 1:
        return "htc-header-only", (body[0] + "\n").encode()
    if r == 2:
        row = body[1].split(",")
        row[rng.randrange(1, len(row))] = rng.choice(["nan", "inf", "-5", "1e308", "", "x"])
        return "htc-bad-cell", "\n".join([body[0], ",".join(row), *body[2:]]).encode()
    if r == 3:
        return "htc-bad-units", (
            "F [kN)] / n [rpm" + body[0][body[0].index(",") :] + "\n" + "\n".join(body[1:])
        ).encode()
    if r == 4:
        return "htc-decreasing", "\n".join([body[0], *reversed(body[1:])]).encode()
    if r == 5:
        return "htc-cp1252", mu.cp1252_degree("\n".join(lines))
    if r == 6:
        return "htc-ragged", "\n".join([body[0], body[1] + ",1", *body[2:]]).encode()
    if r == 7:
        return "htc-huge-values", "\n".join(
            [body[0]]
            + [",".join([c.split(",")[0]] + ["1e300"] * (len(c.split(",")) - 1)) for c in body[1:]]
        ).encode()
    return "htc-long-line", (
        "F [kN] / n [rpm]," + ",".join(str(i) for i in range(20000)) + "\n" + "\n".join(body[1:])
    ).encode()


def mutate_doc(rng: random.Random, doc: dict, base_name: str, files: dict) -> tuple[str, str]:  # noqa: C901 (one branch per mutation class)
    """One mutation of ``doc`` in place: (class, description)."""
    r = rng.random()
    keys = _keys(doc)
    if r < 0.55 and keys:  # a value
        s, k = rng.choice(keys)
        if (s, k) == ("thermal", "htc") and rng.random() < 0.5:
            cls, content = _htc_file(rng)
            files["htc.csv"] = content
            doc[s][k] = rng.choice(["htc.csv", "./htc.csv"])
            return cls, f"{s}.{k} = a table file ({cls})"
        cls, v = mu.pick_value(rng, doc[s][k])
        doc[s][k] = v
        shown = repr(v) if len(repr(v)) < 80 else repr(v)[:60] + f"... ({len(repr(v))} chars)"
        return f"{s}.{k}={cls}", f"{s}.{k} = {shown}"
    if r < 0.63 and keys:  # missing key or section
        if rng.random() < 0.7:
            s, k = rng.choice(keys)
            del doc[s][k]
            return "missing-key", f"removed {s}.{k}"
        s = rng.choice([x for x in doc if x != "set"] or ["set"])
        del doc[s]
        return "missing-section", f"removed [{s}]"
    if r < 0.70:  # unknown keys and sections
        sections = [x for x in doc if x != "set"] or ["clutch"]
        s = rng.choice(sections)
        choice = rng.randrange(6)
        if choice == 0:
            _table(doc, s)["bogus_key"] = 1
            return "unknown-key", f"{s}.bogus_key = 1"
        if choice == 1:
            doc["bogus_section"] = {"x": 1}
            return "unknown-section", "[bogus_section] x = 1"
        if choice == 2:
            _table(doc, s)["a.b"] = 1
            return "quoted-dotted-key", f'{s}."a.b" = 1'
        if choice == 3:
            _table(doc, s)["\u00fcber"] = "1 m"
            return "unicode-key", f"{s}.\u00fcber"
        if choice == 4:
            doc[s] = rng.choice([5, "x", [1, 2], True])
            return "section-scalar", f"{s} = {doc[s]!r}"
        doc[s + "_x" * rng.randrange(1, 3)] = {"y": 1}
        return "unknown-section", f"[{s}_x]"
    if r < 0.84:  # the [set] table
        meta = _table(doc, "set")
        field = rng.choice(["name", "base", "base", "description", "set-scalar", "unknown"])
        if field == "set-scalar":
            doc["set"] = rng.choice([5, "cst-example", []])
            return "set-scalar", f"set = {doc['set']!r}"
        if field == "unknown":
            meta[rng.choice(["bsae", "nmae", "source", "version", "x" * 300])] = "x"
            return "set-unknown", "an unknown [set] key"
        vals = {
            "name": [
                "../../x",
                "/abs/x",
                "a" * 300,
                "",
                "a/b",
                "a\nb",
                "x\u0000y",
                5,
                [],
                ".",
                "..",
                "CON",
                "-rf",
                "name with spaces",
                "\u00e9t\u00e9",
            ],
            "base": [
                base_name[:-1] + "x",
                base_name.replace("e", "3"),
                "cst-exmaple",
                "b" * 300,
                "p.toml",
                "./p.toml",
                "/etc/passwd",
                "../../x",
                "",
                5,
                True,
                [],
                "ivanovic2009" if base_name != "ivanovic2009" else "cst-example",
                "base.toml",
                "/dev/null",
                "cst-start",
                "nonexistent.toml",
            ],
            "description": ["d" * 100_000, 5, ["a"], Inline_({"a": 1}), "\u0000", ""],
        }[field]
        v = rng.choice(vals)
        if v == "base.toml":
            files["base.toml"] = rng.choice(
                [
                    mu.cp1252_degree((doors.data_dir("params") / f"{base_name}.toml").read_text()),
                    b'[set]\nbase = "p.toml"\n',
                    b"\x00\x01\x02",
                    b'[set]\nbase = "base.toml"\n',
                ]
            )
        if v == "/abs/x":
            v = "{d}/../../escape/abs-name"  # an absolute path (run_case fills in {d})
        meta[field] = v
        shown = repr(v) if len(repr(v)) < 60 else f"{repr(v)[:40]}... ({len(repr(v))} chars)"
        return f"set.{field}", f"set.{field} = {shown}"
    if r < 0.87:  # deep tables
        s = rng.choice([x for x in doc if x != "set"] or ["clutch"])
        cls, text = mu.deep_table(rng, s)
        files["__append__"] = files.get("__append__", b"") + text.encode()
        return cls, f"appended a deep table under [{s}] ({cls})"
    if r < 0.95:  # duplicated and repeated keys (TOML errors), arrays of tables
        s = rng.choice([x for x in doc if x != "set"] or ["clutch"])
        if rng.random() < 0.5:
            files["__append__"] = files.get("__append__", b"") + f"\n[{s}]\nx = 1\n".encode()
            return "duplicate-table", f"[{s}] twice"
        doc[s] = [dict(doc[s]) if isinstance(doc[s], dict) else {"x": 1}] * 2
        return "array-of-tables", f"[[{s}]] twice"
    return "bytes", "byte-level"  # applied after writing


def Inline_(d):  # noqa: N802 - reads like the class
    return mu.Inline(d)


def make(seed: int) -> Case:
    rng = random.Random(f"params-{seed}")
    base_name = rng.choice(sorted(BASES))
    doc = copy.deepcopy(BASES[base_name])
    files: dict[str, bytes] = {}
    n = rng.choice([1, 1, 1, 2, 2, 3])
    classes, descs, byte_level = [], [], False
    for _ in range(n):
        cls, desc = mutate_doc(rng, doc, base_name, files)
        if cls == "bytes":
            byte_level = True
            continue
        classes.append(cls)
        descs.append(desc)
    text = mu.dumps(doc)
    data = text.encode("utf-8") + files.pop("__append__", b"")
    if byte_level:
        cls, data = mu.byte_mutation(rng, data)
        classes.append(cls)
        descs.append(f"bytes: {cls}")
    files = {k: v for k, v in files.items()}
    files["p.toml"] = data
    kind = "+".join(classes) if classes else "none"
    scenario = rng.choice(SCENARIOS[base_name])
    if rng.random() < 0.08:
        scenario = rng.choice(sum(SCENARIOS.values(), []))  # a set on the other kind of run
    if rng.random() < 0.15:
        argv = ["params", "show", "{d}/p.toml"]
        if rng.random() < 0.5:
            argv.append("--json")
    else:
        duration = rng.choice([5, 10, 10, 20, 30])
        argv = ["run", scenario, "--params", "{d}/p.toml", "--out", "{d}/out"]
        if rng.random() < 0.7:
            argv += ["--duration", str(duration), "--output-interval", str(duration / 5)]
        else:
            argv += [
                "--set",
                f"scenario.duration={duration}",
                "--set",
                f"scenario.output_interval={duration / 5}",
            ]
        if seed % PLOT_EVERY:
            argv.append("--no-plot")
    return Case(
        FAMILY,
        seed,
        argv,
        f"{base_name}: " + "; ".join(descs),
        kind=kind,
        files=files,
        plot="draw"
        if seed % PLOT_EVERY == 0
        else "figures"
        if seed % FIGURES_EVERY == 0
        else "fake",
        timeout=PLOT_TIMEOUT if seed % PLOT_EVERY == 0 else harness.CASE_TIMEOUT,
    )
