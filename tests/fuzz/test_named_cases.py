"""Regression tests for every input named in issue 13: each runs in-process in a forked
worker (so that a hang or a crash fails the test instead of stopping the suite) and is
checked as the fuzz families check their cases, plus the behaviour the issue asks for.

Expectations:
  refused  exit 2, every stderr line starting with "error:", nothing else wrong
  clean    no traceback, hang, crash, NaN/inf/absurd output (exit 0 or 2)
  ok       exit 0 and clean
"""

from __future__ import annotations

import re

import doors
import fam_logs
import harness
import pytest
from harness import Case

PARAMS = (doors.data_dir("params") / "cst-example.toml").read_text()
RIG = (doors.data_dir("params") / "ivanovic2009.toml").read_text()
THERMAL = (doors.data_dir("scenarios") / "thermal-step.toml").read_text()
CST_START = (doors.data_dir("scenarios") / "cst-start.toml").read_text()
LOG = fam_logs._text(fam_logs.HEADER, fam_logs.ROWS)
MAP = fam_logs.MAP
RUN = ["--no-plot", "--out", "{d}/out", "--duration", "10", "--output-interval", "1"]


def params_with(old: str, new: str, text: str = PARAMS) -> bytes:
    assert old in text, old
    return text.replace(old, new, 1).encode()


def run_params(data: bytes, scenario: str = "cst-start") -> dict:
    return {"argv": ["run", scenario, "--params", "{d}/p.toml", *RUN], "files": {"p.toml": data}}


def log_with(row: int, column: str, value: str) -> bytes:
    rows = [list(r) for r in fam_logs.ROWS]
    j = fam_logs.COLS[column]
    for i in [row] if row >= 0 else range(len(rows)):
        rows[i][j] = value
    return fam_logs._text(fam_logs.HEADER, rows).encode()


def replay(log: bytes = LOG.encode(), mp: bytes = MAP, *extra: str, cmd="replay") -> dict:
    return {
        "argv": [cmd, "{d}/log.csv", "--map", "{d}/log.map.toml", "--out", "{d}/out", *extra],
        "files": {"log.csv": log, "log.map.toml": mp},
    }


STUDY = """[study]
name = "named"
scenario = "cst-start"
duration = "70 s"
seed = 7
outputs = ["peak_disc_temperature", "clutch_heat"]
[oat]
steps = [0.1]
series_points = 11
[sobol]
n = 2
[morris]
trajectories = 2
levels = 4
[mc]
n = 3
series_points = 11
[[factor]]
name = "clutch.friction_offset"
relative = 0.1
[[factor]]
name = "thermal.htc_scale"
relative = 0.1
"""


def study_with(method: str, old: str, new: str) -> dict:
    assert old in STUDY, old
    return {
        "argv": ["sensitivity", method, "{d}/study.toml", "--out", "{d}/out", "--workers", "1"],
        "files": {"study.toml": STUDY.replace(old, new, 1).encode()},
    }


def scenario_with(old: str, new: str, text: str = THERMAL) -> dict:
    assert old in text, old
    return {
        "argv": ["run", "{d}/scenario.toml", *RUN],
        "files": {"scenario.toml": text.replace(old, new, 1).encode()},
    }


UNIT_5000 = "*".join(["m"] * 5000)
# the shipped HTC table with every HTC cell 1e300 (forces in the first column kept)
HTC_1E300 = "\n".join(
    ln
    if ln.startswith("#") or ln.startswith("F") or not ln.strip()
    else ",".join([ln.split(",")[0]] + ["1e300"] * (len(ln.split(",")) - 1))
    for ln in (doors.data_dir("htc") / "ivanovic2009-illustrative.csv").read_text().splitlines()
).encode()

CASES = {
    # -- pint errors on unit strings ----------------------------------------------------
    "unit 1 m)": ("refused", run_params(params_with('"0.48 m"', '"0.48 m)"'))),
    "unit 1 (m": ("refused", run_params(params_with('"0.48 m"', '"0.48 (m"'))),
    "unit 1 kN/0": ("refused", run_params(params_with('"15 kN"', '"15 kN/0"'))),
    "unit of 5000 terms": ("refused", run_params(params_with('"0.48 m"', f'"0.48 {UNIT_5000}"'))),
    # -- non-UTF-8 TOML: read as Windows-1252 with a note -------------------------------
    "params in Windows-1252": (
        "ok",
        run_params(("# 40 \u00b0C oil\n" + PARAMS).encode("cp1252")),
    ),
    "scenario in Windows-1252": (
        "ok",
        {
            "argv": ["run", "{d}/scenario.toml", *RUN],
            "files": {"scenario.toml": ("# 40 \u00b0C\n" + THERMAL).encode("cp1252")},
        },
    ),
    "study in Windows-1252": (
        "ok",
        {
            "argv": ["sensitivity", "oat", "{d}/study.toml", "--out", "{d}/out", "--workers", "1"],
            "files": {"study.toml": ("# 40 \u00b0C\n" + STUDY).encode("cp1252")},
            "plot": "figures",  # it runs to its figures: real ones, with a stub savefig
        },
    ),
    "log map in Windows-1252": (
        "ok",
        {
            **replay(LOG.encode(), ("# \u00b0C\n" + MAP.decode()).encode("cp1252")),
            "plot": "figures",  # it runs to its figures: real ones, with a stub savefig
        },
    ),
    # -- long names ------------------------------------------------------------------------
    "300-character base": (
        "refused",
        run_params(params_with('name = "cst-example"', f'base = "{"b" * 300}"')),
    ),
    "300-character set name": (
        "clean",
        run_params(params_with('name = "cst-example"', f'name = "{"n" * 300}"')),
    ),
    # -- scenarios ---------------------------------------------------------------------------
    "kinematics = []": (
        "refused",
        scenario_with('kinematics = "prescribed-slip"', "kinematics = []"),
    ),
    "clutch_control = {}": (
        "refused",
        scenario_with('clutch_control = "prescribed-torque"', "clutch_control = {}"),
    ),
    "input time repeated three times": (
        "clean",
        scenario_with(
            'time = ["0 s", "120 s", "120 s", "240 s"]\nvalue = ["25 rpm", "25 rpm", "10 rpm", '
            '"10 rpm"]',
            'time = ["0 s", "120 s", "120 s", "120 s", "240 s"]\nvalue = ["25 rpm", "25 rpm", '
            '"15 rpm", "10 rpm", "10 rpm"]',
        ),
    ),
    # -- logs --------------------------------------------------------------------------------
    "log cell 1e308": ("clean", replay(log_with(40, "n_out", "1e308"))),
    "log field of 131072 characters": ("clean", replay(log_with(40, "P_in", "1" * 131_072))),
    "binary map": ("refused", replay(LOG.encode(), bytes(range(256)) * 4)),
    # -- study files --------------------------------------------------------------------------
    'overrides = "x"': ("refused", study_with("oat", "seed = 7", 'seed = 7\noverrides = "x"')),
    'seed = "abc"': ("refused", study_with("mc", "seed = 7", 'seed = "abc"')),
    "seed = -5": ("refused", study_with("mc", "seed = 7", "seed = -5")),
    "duration = 0": ("refused", study_with("oat", 'duration = "70 s"', "duration = 0")),
    'duration = "-5 s"': ("refused", study_with("oat", 'duration = "70 s"', 'duration = "-5 s"')),
    "duration = nan": ("refused", study_with("oat", 'duration = "70 s"', "duration = nan")),
    "outputs = 5": (
        "refused",
        study_with("oat", 'outputs = ["peak_disc_temperature", "clutch_heat"]', "outputs = 5"),
    ),
    "[mc] n = 0": ("refused", study_with("mc", "n = 3", "n = 0")),
    '[mc] n = "many"': ("refused", study_with("mc", "n = 3", 'n = "many"')),
    "[mc] percentiles outside 0-100": (
        "refused",
        study_with("mc", "n = 3", "n = 3\npercentiles = [-5, 150]"),
    ),
    "[sobol] n = 0": ("refused", study_with("sobol", "n = 2", "n = 0")),
    "[sobol] n = 2**40": ("refused", study_with("sobol", "n = 2", f"n = {2**40}")),
    "[morris] levels = 1": ("refused", study_with("morris", "levels = 4", "levels = 1")),
    "[morris] trajectories = 0": (
        "refused",
        study_with("morris", "trajectories = 2", "trajectories = 0"),
    ),
    "[oat] steps = [0]": ("refused", study_with("oat", "steps = [0.1]", "steps = [0]")),
    '[oat] steps = ["a"]': ("refused", study_with("oat", "steps = [0.1]", 'steps = ["a"]')),
    "[oat] steps = 5": ("refused", study_with("oat", "steps = [0.1]", "steps = 5")),
    # -- options ------------------------------------------------------------------------------
    "fit --engagements a": (
        "refused",
        replay(LOG.encode(), MAP, "--free", "F_spring", "--engagements", "a", cmd="fit"),
    ),
    "synth-log --seed -1": ("refused", {"argv": ["synth-log", "--out", "{d}/out", "--seed", "-1"]}),
    "synth-log --name a/b": (
        "refused",
        {"argv": ["synth-log", "--out", "{d}/out", "--name", "a/b"]},
    ),
    "--workers -1": (
        "refused",
        {
            "argv": ["sensitivity", "oat", "{d}/study.toml", "--out", "{d}/out", "--workers", "-1"],
            "files": {"study.toml": STUDY.encode()},
        },
    ),
    "--workers -3": (
        "refused",
        {
            "argv": ["sensitivity", "oat", "{d}/study.toml", "--out", "{d}/out", "--workers", "-3"],
            "files": {"study.toml": STUDY.encode()},
        },
    ),
    "--scheduler bogus://x": (
        "refused",
        {
            "argv": [
                "sensitivity",
                "oat",
                "{d}/study.toml",
                "--out",
                "{d}/out",
                "--scheduler",
                "bogus://x",
            ],
            "files": {"study.toml": STUDY.encode()},
        },
    ),
    "synth-log --out into a read-only folder": (
        "refused",
        {"argv": ["synth-log", "--out", "{d}/ro/out"], "readonly": ("ro",)},
    ),
    "--set thermal.htc=/etc/passwd": (
        "refused",
        {"argv": ["run", "cst-start", *RUN, "--set", "thermal.htc=/etc/passwd"]},
    ),
    "fmu export --set thermal.htc=/etc/passwd": (
        "refused",
        {
            "argv": ["fmu", "export", "--out", "{d}/out/x.fmu", "--set", "thermal.htc=/etc/passwd"],
            "timeout": 30,
        },
    ),
    # -- silent NaN or absurd output with exit 0 ----------------------------------------------
    "replay --tau-comp nan": ("clean", replay(LOG.encode(), MAP, "--tau-comp", "nan")),
    "replay --tau-comp 1e308": ("clean", replay(LOG.encode(), MAP, "--tau-comp", "1e308")),
    "log power 1e308 in one cell": ("clean", replay(log_with(45, "P_in", "1e308"))),
    "log power -1e308 in one cell": ("clean", replay(log_with(45, "P_in", "-1e308"))),
    "oil temperature 1e300": ("clean", replay(log_with(-1, "T_oil", "1e300"))),
    "[oat] steps = [nan]": ("clean", study_with("oat", "steps = [0.1]", "steps = [nan]")),
    "a study whose runs never lock (lockup_time an empty cell)": (
        "ok",
        study_with(
            "mc",
            'duration = "70 s"\nseed = 7\noutputs = ["peak_disc_temperature", "clutch_heat"]',
            'duration = "10 s"\nseed = 7\noutputs = ["clutch_heat", "lockup_time"]',
        ),
    ),
    # -- implausible numbers in table and map files ---------------------------------------
    "HTC table of 1e300": (
        "refused",
        {
            "argv": [
                "run",
                "thermal-step",
                "--params",
                "{d}/p.toml",
                "--set",
                "thermal.htc={d}/h.csv",
                *RUN,
            ],
            "files": {"p.toml": RIG.encode(), "h.csv": HTC_1E300},
        },
    ),
    "map nominal of 1e308 W": (
        "refused",
        replay(LOG.encode(), MAP.replace(b'"800000 W"', b'"1e308 W"')),
    ),
}


@pytest.mark.parametrize("name", list(CASES))
def test_named_input(name, fuzz_work):
    expect, spec = CASES[name]
    case = Case(
        "named",
        0,
        spec["argv"],
        name,
        kind=name,
        files=spec.get("files", {}),
        plot=spec.get("plot", "fake"),
        timeout=spec.get("timeout", 10.0),
        readonly=spec.get("readonly", ()),
        forbid=("root:x:0:0",),
    )
    out = harness.run_one(case, fuzz_work)
    problems = [f for f in out["failing"]]
    assert not problems, harness.describe(out)
    if expect == "refused":
        assert out["rc"] == 2, harness.describe(out)
    elif expect == "ok":
        assert out["rc"] == 0, harness.describe(out)
    else:
        assert out["rc"] in (0, 2), harness.describe(out)


# -- unclear errors ----------------------------------------------------------------------


def _one(argv, files=None, timeout=10.0, **kw) -> dict:
    case = Case(
        "named", 0, argv, " ".join(argv), files=files or {}, plot="fake", timeout=timeout, **kw
    )
    return harness.run_one(case, _one.work)


@pytest.fixture(autouse=True)
def _work(fuzz_work):
    _one.work = fuzz_work


def test_a_base_typo_does_not_hide_the_other_faults():
    data = params_with('name = "cst-example"', 'base = "cst-exmaple"')
    data = data.replace(b'"0.48 m"', b'"0.48 kg"')
    out = _one(["params", "show", "{d}/p.toml"], {"p.toml": data})
    lines = [ln for ln in out["stderr"].splitlines() if ln.startswith("error:")]
    assert out["rc"] == 2, harness.describe(out)
    assert any("base" in ln for ln in lines) and any("ring_radius" in ln for ln in lines), (
        "both the base and gearbox.ring_radius should be reported:\n" + out["stderr"]
    )


def test_a_pressure_given_for_a_force_is_named_a_pressure():
    out = _one(["params", "show", "{d}/p.toml"], {"p.toml": params_with('"15 kN"', '"18 bar"')})
    assert out["rc"] == 2, harness.describe(out)
    assert "a pressure" in out["stderr"], out["stderr"]
    assert "[mass]" not in out["stderr"], out["stderr"]


def test_a_parameter_file_given_as_a_scenario_is_recognised_in_one_line():
    out = _one(["run", "{d}/p.toml", *RUN], {"p.toml": PARAMS.encode()})
    lines = [ln for ln in out["stderr"].splitlines() if ln.strip()]
    assert out["rc"] == 2, harness.describe(out)
    assert len(lines) == 1, "one line saying it is a parameter set:\n" + out["stderr"]


def test_out_dev_null_does_not_say_file_exists():
    out = _one(["run", "cst-start", "--no-plot", "--duration", "5", "--out", "/dev/null"])
    assert out["rc"] == 2, harness.describe(out)
    assert "File exists" not in out["stderr"], out["stderr"]


@pytest.mark.parametrize(
    "argv, option",
    [(["run", "--help"], "--fixed-step"), (["sensitivity", "--help"], "--workers")],
)
def test_zero_is_documented_or_refused(argv, option):
    """--fixed-step 0 means off and --workers 0 all cores, silently: either the help
    says so, or 0 is refused."""
    value_run = {
        "--fixed-step": [
            "run",
            "cst-start",
            "--no-plot",
            "--duration",
            "5",
            "--out",
            "{d}/out",
            "--fixed-step",
            "0",
        ],
        "--workers": ["sensitivity", "oat", "{d}/study.toml", "--out", "{d}/out", "--workers", "0"],
    }[option]
    refused = _one(value_run, {"study.toml": STUDY.encode()})
    if refused["rc"] == 2:
        return
    helptext = _one(argv)["stdout"]
    para = re.search(r"\n  " + re.escape(option) + r"[^\n]*(?:\n {6,}[^\n]*)*", helptext)
    assert para and re.search(r"\b0\b", para.group(0)), (
        f"{option} 0 is accepted (exit {refused['rc']}) and the help does not say what 0 "
        f"means:\n{para.group(0) if para else helptext}"
    )


def test_fit_on_a_log_with_times_offset_by_1e17_s():
    """fit returned F_spring = 0.14 N +- 1017 there: refuse, or fit as without the offset."""
    rows = [list(r) for r in fam_logs.ROWS]
    for r in rows:
        r[0] = repr(float(r[0]) + 1e17)
    data = fam_logs._text(fam_logs.HEADER, rows).encode()
    spec = replay(data, MAP, "--free", "F_spring", cmd="fit")
    out = _one(spec["argv"], spec["files"], timeout=20)
    assert not out["failing"], harness.describe(out)
    if out["rc"] == 2:
        return
    assert out["rc"] == 0, harness.describe(out)
    m = re.search(r"clutch\.return_spring_force\s+N\s+\S+\s+(\S+)", out["stdout"])
    assert m, out["stdout"]
    assert 5e3 < float(m.group(1)) < 5e4, f"fitted F_spring {m.group(1)} N:\n{out['stdout']}"


def test_messages_do_not_quote_the_passwd_file_anywhere():
    for argv in (
        ["params", "show", "cst-example", "--set", "thermal.htc=/etc/passwd"],
        ["params", "show", "/etc/passwd"],
        ["run", "/etc/passwd", "--no-plot"],
    ):
        out = _one(argv, forbid=("root:x:0:0",))
        leaks = [f for f in out["findings"] if f["kind"] == "leak"]
        assert not leaks, harness.describe(out)


def test_an_ordinary_run_passes_the_checks():
    """The checks themselves: an unmutated run is clean, so a failure above is the input's."""
    out = _one(["run", "cst-start", *RUN])
    assert out["rc"] == 0 and not out["failing"], harness.describe(out)
