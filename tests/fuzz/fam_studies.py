"""Family "studies": mutated scenario files through ``cstsim run`` and mutated study
files through ``cstsim sensitivity METHOD``.

The shipped studies are first made small (70 s runs, two factors, a handful of
samples) so that an unmutated study runs in a fraction of a second; the mutations
then change one to three fields.
"""

from __future__ import annotations

import copy
import math
import random
import tomllib

import doors
import fam_logs
import harness
import mutate as mu
from harness import Case

FAMILY = "studies"
COUNT = 300
SCENARIO_SHARE = 0.45
FIGURES_EVERY = 50

SCENARIOS = {p.stem: tomllib.loads(p.read_text()) for p in doors.shipped("scenarios")}
STUDIES = {p.stem: tomllib.loads(p.read_text()) for p in doors.shipped("studies")}
PARAM_TEXT = (doors.data_dir("params") / "cst-example.toml").read_bytes()
LOG_CSV = fam_logs._text(fam_logs.HEADER, fam_logs.ROWS).encode()

SMALL = {
    "oat": {"steps": [0.1], "series_points": 11},
    "sobol": {"n": 2},
    "morris": {"trajectories": 2, "levels": 4},
    "mc": {"n": 3, "series_points": 11},
}
DURATION = "70 s"  # cst-start locks at about 65 s: a run that never locks is a mutation's doing


def small_study(name: str) -> dict:
    doc = copy.deepcopy(STUDIES[name])
    head = doc["study"]
    if "log" in head:
        head["log"] = "log.csv"
        head["map"] = "log.map.toml"
    else:
        head["duration"] = DURATION
    doc["factor"] = doc["factor"][:2]
    for section, values in SMALL.items():
        doc[section] = dict(values)
    return doc


def _scenario_mutation(rng, doc: dict, files: dict) -> tuple[str, str]:  # noqa: C901 (one branch per mutation class)
    scn = doc.setdefault("scenario", {}) if isinstance(doc.get("scenario"), dict) else {}
    r = rng.randrange(18)
    if r == 0:
        v = rng.choice([[], mu.Inline({}), "", 5, "gearboxx", "prescribed_slip", None])
        scn["kinematics"] = v if v is not None else "gearbox"
        return "kinematics", f"kinematics = {v!r}"
    if r == 1:
        v = rng.choice([mu.Inline({}), [], "", "prescribed", "pressure-pi ", 0])
        scn["clutch_control"] = v
        return "clutch_control", f"clutch_control = {v!r}"
    if r in (2, 3):
        inputs = doc.setdefault("inputs", {}) if isinstance(doc.get("inputs"), dict) else {}
        sig = rng.choice(
            [
                "slip_speed",
                "applied_force",
                "ring_speed_reference",
                "motor_speed_reference",
                "pressure_command",
                "ambient_temperature",
                "bogus_signal",
            ]
        )
        choice = rng.randrange(12)
        unit = {
            "slip_speed": "rpm",
            "applied_force": "kN",
            "ambient_temperature": "degC",
            "pressure_command": "bar",
        }.get(sig, "rad/s")
        body = {"time": ["0 s", "120 s", "240 s"], "value": [f"10 {unit}"] * 3}
        if choice == 0:
            body = {"time": ["0 s", "60 s", "60 s", "60 s", "240 s"], "value": [f"1 {unit}"] * 5}
            cls = "time-repeated-3x"
        elif choice == 1:
            body["time"] = ["0 s", "120 s", "60 s"]
            cls = "time-decreasing"
        elif choice == 2:
            body = {"time": [], "value": []}
            cls = "empty-lists"
        elif choice == 3:
            body["value"] = body["value"][:2]
            cls = "length-mismatch"
        elif choice == 4:
            body["value"] = [rng.choice([math.nan, math.inf, 1e308, "1e308 rpm", "1 (rpm"])] * 3
            cls = "bad-values"
        elif choice == 5:
            body["time"] = [rng.choice(["1e12 s", -1, math.nan, "1e300 s", "0 s"])] * 3
            cls = "bad-times"
        elif choice == 6:
            body["interpolation"] = rng.choice(["cubic", 5, ""])
            cls = "interpolation"
        elif choice == 7:
            body = rng.choice([5, "x", [], mu.Inline({"value": []})])
            cls = "input-not-table"
        elif choice == 8:
            body = {"value": rng.choice(["1e20 rad/s", 1e20, -1e20, "1e20 rpm"])}
            cls = "input-1e20"
        elif choice == 9:
            n = rng.choice([1_000, 20_000])
            body = {"time": [float(i) for i in range(n)], "value": [1.0] * n}
            cls = f"input-{n}-points"
        elif choice == 10:
            body["extra"] = 1
            cls = "input-extra-key"
        else:
            body["time"] = 5
            cls = "time-not-list"
        inputs[sig] = body
        doc["inputs"] = inputs
        return f"inputs.{cls}", f"inputs.{sig} = {str(body)[:80]}"
    if r == 4:
        v = rng.choice(
            [
                "x",
                5,
                [],
                mu.Inline({"motor": "x"}),
                mu.Inline({"bogus": {"a": 1}}),
                mu.Inline({"motor": {"speed": "1e20 rpm"}}),
                mu.Inline({"thermal": {"htc_delay": 1e-7}}),
            ]
        )
        doc["overrides"] = v
        return "overrides", f"overrides = {v!r}"
    if r in (5, 6):
        v = rng.choice(
            [
                0,
                -1,
                math.nan,
                math.inf,
                "1e12 s",
                "0 s",
                "abc",
                [],
                "1 (s",
                1e-300,
                "-5 s",
                True,
                "1e999 s",
            ]
        )
        scn["duration"] = v
        return "duration", f"duration = {v!r}"
    if r == 7:
        v = rng.choice([0, 1e-9, math.nan, "1e-300 s", -1, "1 s)", 1e12])
        scn["output_interval"] = v
        return "output_interval", f"output_interval = {v!r}"
    if r == 8:
        v = rng.choice(
            ["nonexistent", "", 5, "../../x", "/etc/passwd", "cst-start", "p" * 300, "ivanovic2009"]
        )
        scn["params"] = v
        return "params", f"params = {v!r}"
    if r == 9:
        v = rng.choice(["../../x", "{d}/../../escape/abs-name", "n" * 300, "", "a/b", 5])
        scn["name"] = v
        return "name", f"name = {v!r}"
    if r == 10:
        scn[rng.choice(["descripton", "bogus", "seed"])] = 1
        return "unknown-key", "an unknown [scenario] key"
    if r == 11:
        doc[rng.choice(["input", "override", "set", "clutch"])] = {"x": 1}
        return "unknown-table", "an unknown table"
    if r == 12:
        return "param-file-as-scenario", "a parameter file given as a scenario"
    if r == 13:
        return "study-as-scenario", "a study file given as a scenario"
    if r == 14:
        doc["scenario"] = rng.choice([5, "x", []])
        return "scenario-not-table", "scenario = scalar"
    if r == 15:
        scn["description"] = rng.choice(["d" * 100_000, 5, "\u0000"])
        return "description", "odd description"
    if r == 16:
        doc.pop("scenario", None)
        return "no-scenario-table", "no [scenario] table"
    return "bytes", "byte-level"


def _study_mutation(rng, doc: dict, files: dict) -> tuple[str, str, str | None]:  # noqa: C901 (one branch per mutation class)
    """(class, description, the method it aims at or None)."""
    head = doc["study"] if isinstance(doc.get("study"), dict) else doc.setdefault("study", {})
    r = rng.randrange(22)
    if r == 0:
        head["overrides"] = rng.choice(
            [
                "x",
                5,
                [],
                mu.Inline({"bogus.key": 1}),
                mu.Inline({"clutch.area_scale": "x"}),
                mu.Inline({"thermal.htc_delay": 1e-7}),
            ]
        )
        return "overrides", f"overrides = {head['overrides']!r}", None
    if r == 1:
        head["seed"] = rng.choice(["abc", -5, 2**64, 1.5, True, -(2**70), math.nan])
        return "seed", f"seed = {head['seed']!r}", None
    if r == 2:
        head["duration"] = rng.choice(
            [0, -1, "-5 s", math.nan, "nan s", "1e12 s", "abc", "0 s", [], "1e-300 s", math.inf]
        )
        return "duration", f"duration = {head['duration']!r}", None
    if r == 3:
        head["outputs"] = rng.choice(
            [5, [], ["bogus"], "peak_disc_temperature", [5], ["clutch_heat"] * 3]
        )
        return "outputs", f"outputs = {head['outputs']!r}", None
    if r in (4, 5):
        v = rng.choice([0, "many", -1, 1.5, 2**40, 1, True, math.nan])
        doc["mc"]["n"] = v
        return "mc.n", f"[mc] n = {v!r}", "mc"
    if r == 6:
        v = rng.choice([[-5, 150], ["a"], [], [50, math.nan], 5, [0, 100], [50, 50], [1e300]])
        doc["mc"]["percentiles"] = v
        return "mc.percentiles", f"[mc] percentiles = {v!r}", "mc"
    if r == 7:
        v = rng.choice([1e8, 100_000_000, 1, 2, True, "x", 0])
        doc[rng.choice(["mc", "oat"])]["series_points"] = v
        return "series_points", f"series_points = {v!r}", None
    if r == 8:
        doc["mc"]["temperature_limit"] = rng.choice(["abc", math.nan, "1e308 degC", [], -500])
        return "mc.temperature_limit", "odd temperature_limit", "mc"
    if r in (9, 10):
        v = rng.choice([0, 2**40, 3, -1, "x", 1.5, 1, 2**20])
        doc["sobol"]["n"] = v
        return "sobol.n", f"[sobol] n = {v!r}", "sobol"
    if r == 11:
        k = rng.choice(["second_order", "resamples"])
        doc["sobol"][k] = rng.choice(["yes", 0, -1, 2**40, math.nan])
        return f"sobol.{k}", f"[sobol] {k} = {doc['sobol'][k]!r}", "sobol"
    if r == 12:
        doc["morris"]["levels"] = rng.choice([1, 0, -1, "x", 2.5, 10**6, 3])
        return "morris.levels", f"[morris] levels = {doc['morris']['levels']!r}", "morris"
    if r == 13:
        doc["morris"]["trajectories"] = rng.choice([0, -1, 10**9, "x", 1, 1.5])
        return "morris.trajectories", f"trajectories = {doc['morris']['trajectories']!r}", "morris"
    if r == 14:
        doc["morris"]["quantiles"] = rng.choice(
            [[0.9, 0.1], [0, 1], "x", [0.5], [-1, 2], [math.nan, 0.5]]
        )
        return "morris.quantiles", f"quantiles = {doc['morris']['quantiles']!r}", "morris"
    if r in (15, 16):
        v = rng.choice(
            [[0], ["a"], 5, [math.nan], [math.inf], [-1], [1e300], [], [-2], [0.1] * 50, [1e-300]]
        )
        doc["oat"]["steps"] = v
        return "oat.steps", f"[oat] steps = {v!r}", "oat"
    if r in (17, 18):
        if not isinstance(doc.get("factor"), list) or not doc["factor"]:
            doc["factor"] = copy.deepcopy(STUDIES["thesis-ch6"]["factor"][:1])
        f = doc["factor"][rng.randrange(len(doc["factor"]))]
        choice = rng.randrange(11)
        if choice == 0:
            f["relative"] = rng.choice([0, 1, math.nan, -0.1, "x", 1e300])
        elif choice == 1:
            f.pop("relative", None)
            f.update({"low": "27 kN", "high": "12 kN"})
        elif choice == 2:
            f["distribution"] = rng.choice(["weird", 5, ""])
        elif choice == 3:
            f.pop("relative", None)
            f.update({"distribution": "normal", "mean": 0.12, "std": rng.choice([0, -1, math.nan])})
        elif choice == 4:
            f.pop("relative", None)
            f.update(
                {
                    "distribution": "lognormal",
                    "median": rng.choice([0, -1, 1]),
                    "sigma": rng.choice([-1, 0, math.inf]),
                }
            )
        elif choice == 5:
            f["name"] = rng.choice(
                ["bogus.param", 5, "", "clutch.lockup_model", "scenario.duration"]
            )
        elif choice == 6:
            doc["factor"].append(dict(doc["factor"][0]))
        elif choice == 7:
            f.pop("relative", None)
            f.update({"low": "1 kg", "high": "2 kg"})
        elif choice == 8:
            doc["factor"] = rng.choice([5, "x", []])
        elif choice == 9:
            f.pop("name", None)
        else:
            f.pop("relative", None)
            f.update({"distribution": "triangular", "low": 1, "mode": 5, "high": 2})
        return "factor", f"factor mutation {choice}", None
    if r == 19:
        k = rng.choice(["rtol", "scenario", "params", "log", "map"])
        v = {
            "rtol": ["x", 0, math.nan, -1, 1e300],
            "scenario": ["nonexistent", "p.toml", "bad-scenario.toml"],
            "params": ["nonexistent", "p.toml", "scenario.toml"],
            "log": ["missing.csv", "log.csv"],
            "map": ["binary.map.toml", "missing.map.toml"],
        }[k]
        head[k] = rng.choice(v)
        return f"study.{k}", f"study.{k} = {head[k]!r}", None
    if r == 20:
        doc.pop("study", None)
        return "no-study-table", "no [study] table", None
    return "bytes", "byte-level", None


def make(seed: int) -> Case:
    rng = random.Random(f"studies-{seed}")
    files: dict[str, bytes] = {
        "p.toml": PARAM_TEXT,
        "log.csv": LOG_CSV,
        "log.map.toml": fam_logs.MAP,
        "binary.map.toml": bytes(range(256)) * 3,
        "bad-scenario.toml": b"[scenario]\nkinematics = []\n",
    }
    classes, descs = [], []
    byte_level = False
    if rng.random() < SCENARIO_SHARE:
        name = rng.choice(sorted(SCENARIOS))
        doc = copy.deepcopy(SCENARIOS[name])
        raw = None
        for _ in range(rng.choice([1, 1, 2, 3])):
            c, d = _scenario_mutation(rng, doc, files)
            if c == "bytes":
                byte_level = True
            elif c == "param-file-as-scenario":
                raw = PARAM_TEXT
            elif c == "study-as-scenario":
                raw = mu.dumps(small_study("thesis-ch6")).encode()
            classes.append(c)
            descs.append(d)
        data = raw if raw is not None else mu.dumps(doc).encode()
        if byte_level:
            c, data = mu.byte_mutation(rng, data)
            classes.append(c)
        files["scenario.toml"] = data
        argv = ["run", "{d}/scenario.toml", "--no-plot", "--out", "{d}/out"]
        if not any(c in ("duration", "output_interval") for c in classes):
            argv += ["--duration", str(rng.choice([10, 20, 30])), "--output-interval", "2"]
        kind = "scenario:" + "+".join(classes)
        desc = f"scenario {name}: " + "; ".join(descs)
        plot = "fake"
    else:
        name = rng.choice(sorted(STUDIES))
        doc = small_study(name)
        method = None
        for _ in range(rng.choice([1, 1, 2])):
            c, d, m = _study_mutation(rng, doc, files)
            method = method or m
            if c == "bytes":
                byte_level = True
            classes.append(c)
            descs.append(d)
        data = mu.dumps(doc).encode()
        if byte_level:
            c, data = mu.byte_mutation(rng, data)
            classes.append(c)
        files["study.toml"] = data
        files["scenario.toml"] = mu.dumps(SCENARIOS["cst-start"]).encode()
        method = method or rng.choice(["oat", "sobol", "morris", "mc"])
        argv = ["sensitivity", method, "{d}/study.toml", "--out", "{d}/out", "--workers", "1"]
        kind = f"study-{method}:" + "+".join(classes)
        desc = f"study {name} ({method}): " + "; ".join(descs)
        plot = "figures" if seed % FIGURES_EVERY == 0 else "fake"
    timeout = (
        harness.PLOT_TIMEOUT
        if plot == "figures" and argv[0] == "sensitivity"
        else harness.CASE_TIMEOUT * 1.5
    )
    return Case(FAMILY, seed, argv, desc, kind=kind, files=files, plot=plot, timeout=timeout)
