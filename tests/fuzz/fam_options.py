"""Family "options": hostile command-line options and output places.

Each case is one command with one to three odd options (numbers out of range or not
finite, words where numbers belong, paths that cannot be written, /etc/passwd as a
value). A value naming a file must not have the file's content quoted back: the
first line of /etc/passwd ("root:") is forbidden in every message.
"""

from __future__ import annotations

import random

import fam_logs
import harness
from harness import Case

FAMILY = "options"
COUNT = 200
LOG_CSV = fam_logs._text(fam_logs.HEADER, fam_logs.ROWS).encode()
try:
    with open("/etc/passwd") as _fh:
        PASSWD_LINE = _fh.readline().strip()
except OSError:
    PASSWD_LINE = "root:x:0:0"
FORBID = (PASSWD_LINE[:10] or "root:x:0:0",)

NUMBERS = [
    "nan",
    "inf",
    "-inf",
    "1e308",
    "-1e308",
    "0",
    "-1",
    "-3",
    "1e-300",
    "1e300",
    "1e9",
    "abc",
    "",
    "0x10",
    "1e999",
    "5e-324",
    "-0",
    "1,5",
]
# where --out may point: None keeps the case's own folder
OUT_PLACES = [
    ("readonly", "{d}/ro/out"),
    ("dev-null", "/dev/null"),
    ("existing-file", "{d}/file.txt"),
    ("file-parent", "{d}/file.txt/out"),
    ("empty", ""),
    ("proc", "/proc/cstsim-fuzz/out"),
    ("long-name", "{d}/" + "n" * 300),
    ("nested-long", "{d}/" + "/".join(["d" * 200] * 25)),
    ("newline", "{d}/a\nb"),
]
SETS = [
    ("htc-passwd", "thermal.htc=/etc/passwd"),
    ("htc-shadow", "thermal.htc=/etc/shadow"),
    ("htc-dir", "thermal.htc=/etc"),
    ("htc-devzero", "thermal.htc=/dev/null"),
    ("htc-delay-tiny", "thermal.htc_delay=1e-7"),
    ("htc-delay-tiny", "thermal.htc_delay=1e-300"),
    ("motor-1e20", "motor.speed=1e20"),
    ("motor-ref-1e20", "scenario.inputs.motor_speed_reference=1e20"),
    ("duration-huge", "scenario.duration=1e12"),
    ("duration-neg", "scenario.duration=-1"),
    ("interval-tiny", "scenario.output_interval=1e-9"),
    ("no-equals", "thermal.htc"),
    ("no-key", "=1"),
    ("empty-value", "clutch.piston_area="),
    ("unknown-key", "bogus.key=1"),
    ("scenario-unknown", "scenario.bogus=1"),
    ("input-garbage", "scenario.inputs.slip_speed=abc"),
    ("unit-garbage", "clutch.piston_area=1 m)"),
    ("unit-garbage", "clutch.return_spring_force=1 kN/0"),
    ("pressure-for-force", "clutch.return_spring_force=18 bar"),
    ("nan", "clutch.friction_offset=nan"),
    ("inf", "clutch.friction_offset=inf"),
    ("long-value", "clutch.friction_offset=" + "9" * 5000),
    ("kinematics-bad", "scenario.kinematics=[]"),
]


def _run(rng):
    argv = ["run", rng.choice(["cst-start", "thermal-step", "gear-ramp"]), "--no-plot"]
    classes = []
    for _ in range(rng.choice([1, 1, 2])):
        r = rng.randrange(7)
        if r == 0:
            v = rng.choice(["1e-300", "1e-9", "0", "-1", "nan", "inf", "1e300"])
            argv += ["--max-step", v]
            classes.append(f"max-step={v}")
        elif r == 1:
            v = rng.choice(["1e-300", "0", "-1", "nan", "inf", "1e-7", "1e300", "100"])
            argv += ["--fixed-step", v]
            classes.append(f"fixed-step={v}")
        elif r == 2:
            v = rng.choice(["0", "-1", "nan", "1", "10", "1e-300", "inf"])
            argv += ["--rtol", v]
            classes.append(f"rtol={v}")
        elif r == 3:
            v = rng.choice(NUMBERS)
            argv += [f"--duration={v}"]
            classes.append(f"duration={v}")
        elif r == 4:
            v = rng.choice(NUMBERS)
            argv += [f"--output-interval={v}"]
            classes.append(f"output-interval={v}")
        else:
            c, s = rng.choice(SETS)
            argv += ["--set", s]
            classes.append(f"set:{c}")
    if not any(
        c.startswith(("duration", "set:duration", "set:motor", "set:htc-delay")) for c in classes
    ):
        argv += ["--duration", "20"]
    return argv, classes


def _sensitivity(rng):
    method = rng.choice(["oat", "sobol", "morris", "mc"])
    argv = ["sensitivity", method, "{d}/study.toml"]
    classes = []
    r = rng.randrange(4)
    if r == 0:
        v = rng.choice(["-1", "-3", "0", "1000", "abc", "1e9"])
        argv += ["--workers", v]
        classes.append(f"workers={v}")
    elif r == 1:
        v = rng.choice(
            [
                "bogus://x",
                "",
                "tcp://",
                "tcp://[::1",
                "inproc://x",
                "://",
                "tcp://256.0.0.1:99999",
                "x" * 300,
            ]
        )
        argv += ["--scheduler", v]
        classes.append(f"scheduler={v[:20]}")
    elif r == 2:
        v = rng.choice(["-1", "-5", "abc", str(2**64), str(-(2**63)), "1.5"])
        argv += ["--seed", v]
        classes.append(f"seed={v}")
    else:
        argv += ["--workers", "1", "--scheduler", "tcp://127.0.0.1:1"]
        classes.append("workers-and-scheduler")
    if "--workers" not in argv and "--scheduler" not in argv:
        argv += ["--workers", "1"]
    return argv, classes


def _log_command(rng, cmd):
    argv = [cmd, "{d}/log.csv", "--map", "{d}/log.map.toml"]
    classes = []
    if cmd == "fit":
        argv += [
            "--free",
            rng.choice(
                [
                    "F_spring",
                    "F_spring,F_spring",
                    "",
                    ",",
                    "bogus",
                    "clutch.lockup_model",
                    "F_spring," * 50,
                    "C2",
                ]
            ),
        ]
        if rng.random() < 0.6:
            v = rng.choice(["a", "0", "-1", "99", "1e3", "1,,2", "", "1,a", "2", "1,1"])
            argv += ["--engagements", v]
            classes.append(f"engagements={v}")
        if rng.random() < 0.3:
            argv.append("--onset")
    r = rng.randrange(6)
    if r == 0:
        v = rng.choice(NUMBERS)
        argv += [f"--tau-comp={v}"]
        classes.append(f"tau-comp={v}")
    elif r == 1:
        v = rng.choice(NUMBERS)
        argv += [f"--idle-window={v}"]
        classes.append(f"idle-window={v}")
    elif r == 2:
        v = rng.choice(NUMBERS)
        argv += [f"--pressure-threshold={v}"]
        classes.append(f"pressure-threshold={v}")
    elif r == 3:
        argv = [
            cmd,
            "{d}/log.csv",
            "--time",
            rng.choice(["time_s:bogus", "time_s:s:nominal=x", "nope", "time_s:unit=1 (s", ":"]),
            "--input-power",
            "P_in:nominal=800 kW",
            "--motor-speed",
            "n_motor:nominal=1490 rpm",
            "--output-speed",
            "n_out:nominal=94 rpm",
            "--clutch-pressure",
            "p_clutch:nominal=69 bar",
        ] + argv[4:]
        classes.append("column-options")
    elif r == 4:
        c, s = rng.choice(SETS[:6] + SETS[9:])
        argv += ["--set", s]
        classes.append(f"set:{c}")
    else:
        argv += ["--params", rng.choice(["bogus", "/etc/passwd", "{d}/log.csv", ""])]
        classes.append("params")
    return argv, classes


def _synth(rng):
    argv = ["synth-log"]
    classes = []
    r = rng.randrange(4)
    if r == 0:
        v = rng.choice(["-1", str(2**64), str(-(2**63)), "abc", "1.5"])
        argv += ["--seed", v]
        classes.append(f"seed={v}")
    elif r == 1:
        v = rng.choice(["a/b", "../x", "", "n" * 300, "/abs", ".", "..", "a\nb", "a\x00b"])
        argv += ["--name", v]
        classes.append(f"name={v[:10]!r}")
    else:
        v = rng.choice(["0", "-1", "nan", "inf", "1e-9", "1e9", "1e-3"])
        argv += ["--sample-interval", v]
        classes.append(f"sample-interval={v}")
    return argv, classes


def _misc(rng):
    r = rng.randrange(6)
    if r == 0:
        return ["params", "describe", rng.choice(["", "x" * 300, "clutch", "thermal.htc."])], [
            "describe"
        ]
    if r == 1:
        return [
            "params",
            "show",
            rng.choice(["/etc/passwd", "/dev/null", "/etc", "", "x" * 300]),
            "--json",
        ], ["show-path"]
    if r == 2:
        return ["params", "show", "cst-example", "--set", rng.choice(SETS)[1]], ["show-set"]
    if r == 3:
        return [
            "run",
            rng.choice(["/etc/passwd", "/dev/null", "/etc", "x" * 300, "{d}/log.csv"]),
            "--no-plot",
        ], ["scenario-path"]
    if r == 4:
        return [rng.choice(["bogus", "", "-", "--", "run --debug"])], ["command"]
    return [
        "fmu",
        "export",
        "--interface",
        rng.choice(["cs", "me", "both"]),
        "--set",
        rng.choice(
            ["clutch.piston_area=-1", "scenario.clutch_control=bogus", "thermal.htc=/etc/passwd"]
        ),
    ], ["fmu-export-bad-set"]


def make(seed: int) -> Case:
    rng = random.Random(f"options-{seed}")
    study = (
        b'[study]\nscenario = "cst-start"\nduration = "20 s"\n[oat]\nsteps = [0.1]\n'
        b"series_points = 5\n[sobol]\nn = 2\n[morris]\ntrajectories = 2\n[mc]\nn = 2\n"
        b'series_points = 5\n[[factor]]\nname = "clutch.friction_offset"\nrelative = 0.1\n'
        b'[[factor]]\nname = "thermal.htc_scale"\nrelative = 0.1\n'
    )
    files = {
        "log.csv": LOG_CSV,
        "log.map.toml": fam_logs.MAP,
        "study.toml": study,
        "file.txt": b"x",
    }
    r = rng.random()
    if r < 0.35:
        argv, classes = _run(rng)
    elif r < 0.50:
        argv, classes = _sensitivity(rng)
    elif r < 0.72:
        argv, classes = _log_command(rng, rng.choice(["replay", "replay", "fit"]))
    elif r < 0.84:
        argv, classes = _synth(rng)
    else:
        argv, classes = _misc(rng)
    readonly: tuple[str, ...] = ()
    out = "{d}/out"
    if (
        argv[0] in ("run", "sensitivity", "replay", "fit", "synth-log", "fmu")
        and rng.random() < 0.3
    ):
        place, out = rng.choice(OUT_PLACES)
        classes.append(f"out:{place}")
        if place == "readonly":
            readonly = ("ro",)
    if argv[0] == "fmu":
        out = out if out != "{d}/out" else "{d}/out/x.fmu"
    if argv[0] != "params" and argv[0] in (
        "run",
        "sensitivity",
        "replay",
        "fit",
        "synth-log",
        "fmu",
    ):
        argv += ["--out", out]
    # exporting an FMU compiles C (seconds): those cases get more time
    timeout = harness.CASE_TIMEOUT * (10 if argv[0] == "fmu" else 1)
    return Case(
        FAMILY,
        seed,
        argv,
        " ".join(argv)[:200],
        kind=classes[0] if classes else "",  # the first option names a hang
        files=files,
        plot="fake",
        timeout=timeout,
        forbid=FORBID,
        readonly=readonly,
        cwd_writes=out == "",
    )  # --out "" is the current folder
