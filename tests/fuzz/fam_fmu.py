"""Family "fmu": seeded sequences of FMI 2.0 calls on the exported FMU (fmu_fuzz.c).

The FMU is exported once per session with ``cstsim fmu export`` (Co-Simulation and
Model Exchange); a C driver compiled here dlopens its binary and plays the sequences,
each in a child process (in batches; a crashed batch is replayed one sequence per
process), so that a crash or a hang is counted with its seed.
"""

from __future__ import annotations

import subprocess
import xml.etree.ElementTree as ET
import zipfile
from pathlib import Path

import doors
from harness import FamilyReport

FAMILY = "fmu"
COUNT = 5000
CHUNK = 1000  # sequences per driver process (the driver itself forks per batch)
HERE = Path(__file__).resolve().parent


def export(work: Path) -> dict:
    """Export the default FMU, unpack it, write the driver's variable table."""
    work.mkdir(parents=True, exist_ok=True)
    fmu = work / "cst-start.fmu"
    import io
    from contextlib import redirect_stderr, redirect_stdout

    out, err = io.StringIO(), io.StringIO()
    with redirect_stdout(out), redirect_stderr(err):
        rc = doors.cli_main(["fmu", "export", "--out", str(fmu), "--interface", "both"])
    assert rc == 0, f"cstsim fmu export failed ({rc}):\n{out.getvalue()}\n{err.getvalue()}"
    unpacked = work / "unpacked"
    with zipfile.ZipFile(fmu) as z:
        z.extractall(unpacked)
    root = ET.parse(unpacked / "modelDescription.xml").getroot()
    ident = root.find("CoSimulation").get("modelIdentifier")
    so = unpacked / "binaries" / "linux64" / f"{ident}.so"
    lines = []
    for sv in root.iter("ScalarVariable"):
        real, integer = sv.find("Real"), sv.find("Integer")
        el = real if real is not None else integer
        if el is None:
            continue
        lines.append(
            f"{sv.get('valueReference')} {'R' if real is not None else 'I'} "
            f"{sv.get('causality', 'local')} {sv.get('variability', 'continuous')} "
            f"{el.get('start', '0')} {sv.get('name')}"
        )
    vars_file = work / "vars.txt"
    vars_file.write_text("\n".join(lines) + "\n")
    return {"so": so, "vars": vars_file, "guid": root.get("guid"), "fmu": fmu}


def build_driver(work: Path) -> Path:
    exe = work / "fmu_fuzz"
    cmd = [
        doors.gcc(),
        "-std=c11",
        "-O1",
        "-g",
        "-Wall",
        "-Wextra",
        "-Werror",
        f"-I{doors.fmi_headers()}",
        str(HERE / "fmu_fuzz.c"),
        "-o",
        str(exe),
        "-ldl",
        "-lm",
    ]
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, f"cannot build the FMU fuzz driver:\n{proc.stderr}"
    return exe


def drive(exe: Path, fmu: dict, first: int, count: int, *, trace=False, batch=None):
    cmd = [str(exe), str(fmu["so"]), str(fmu["vars"]), fmu["guid"], str(first), str(count)]
    if trace:
        cmd.append("--trace")
    if batch:
        cmd += ["--batch", str(batch)]
    # a sequence hangs for at most a second before the driver kills it
    return subprocess.run(
        cmd, capture_output=True, text=True, errors="replace", timeout=60 + 2 * count
    )


def _call_class(call: str) -> str:
    """fmi2DoStep(0.5, inf) [h inf] -> fmi2DoStep [h inf]; fmi2GetReal(all 98) -> fmi2GetReal."""
    name = call.split("(")[0].strip()
    if "[h " in call:
        name += " " + call[call.index("[h ") :]
    if "after a refused restore" in call:
        name += " after a refused restore"
    return name


def parse(report: FamilyReport, text: str) -> None:
    for line in text.splitlines():
        parts = line.split("\t")
        if parts[0] == "FIND" and len(parts) >= 5:
            seed = int(parts[1])
            report.add(
                seed,
                {"desc": f"FMU sequence {seed} ({'ME' if seed & 1 else 'CS'})"},
                [{"kind": parts[2], "key": parts[3], "detail": parts[4]}],
            )
        elif parts[0] == "SEQ" and len(parts) >= 5:
            seed, outcome, calls, detail = int(parts[1]), parts[2], parts[3], parts[4]
            taint = parts[5] if len(parts) > 5 else ""
            taint_detail = parts[6] if len(parts) > 6 else ""
            state_op = parts[7] if len(parts) > 7 else ""
            report.cases += 1
            report.rc[outcome] += 1
            meta = {"desc": f"FMU sequence {seed} ({'ME' if seed & 1 else 'CS'}), {calls} calls"}
            if outcome in ("crash", "hang"):
                sig, _, call = (
                    detail.partition(" in ")
                    if outcome == "crash"
                    else ("", "", detail.removeprefix("no return from "))
                )
                where = _call_class(call)
                if outcome == "crash":
                    # named by what prepared it (the calls it then happens in vary)
                    after = state_op or f"last hostile call: {taint}"
                    key = f"{sig} after the {after}" if state_op else f"{sig} ({after})"
                    detail = f"in {where}; {taint_detail}"
                else:
                    key = f"{where} does not return (after {taint})"
                    detail = f"{detail}; {taint_detail}"
                report.add(seed, meta, [{"kind": outcome, "key": key, "detail": detail}])
            elif outcome == "crash-in-batch":
                report.add(
                    seed,
                    meta,
                    [
                        {
                            "kind": "crash",
                            "key": "crash only after other sequences in one process",
                            "detail": detail,
                        }
                    ],
                )
