"""The FMI 2.0 FMU: validation, agreement with cstsim run, instances, state, errors.

The FMUs are built once per module by ``cstsim fmu export`` and driven through
FMPy, the way an importer would use them.
"""

import ctypes
import importlib.util
import re
import subprocess
import sys
import textwrap
import zipfile
from dataclasses import replace
from pathlib import Path
from xml.etree import ElementTree

import numpy as np
import pytest
from cbuild import SANITIZE, UBSAN_OPTIONS, WARNINGS, gcc, run_checks
from fmpy import extract, read_model_description, simulate_fmu
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import FMU2Model, FMU2Slave, fmi2CallbackFunctions, fmi2CallbackLoggerTYPE
from fmpy.fmi2 import defaultCallbacks as fmpy_callbacks
from fmpy.validation import validate_fmu

import cstsim
from cstsim.cli import main
from cstsim.core import BELT_OUTPUTS, OUTPUT_NAMES, PARAMETERS, SIGNALS
from cstsim.core import OUTPUTS as OUTPUTS_TABLE
from cstsim.errors import CstError
from cstsim.export import fmu as fmu_export
from cstsim.model.scenario import Signal, load_scenario

ROOT = Path(__file__).resolve().parents[1]  # the repository

OUTPUTS = [n for n in OUTPUT_NAMES if n != "time"]
EXAMPLE = ROOT / "examples" / "fmpy_example.py"
TIGHT = 1e-9  # tolerance of both solvers where the FMU is compared with cstsim run


@pytest.fixture(scope="module")
def built(tmp_path_factory):
    d = tmp_path_factory.mktemp("fmu")
    out = {}
    for scn in ("gear-ramp", "cst-start"):
        out[scn] = fmu_export.export(d / f"{scn}.fmu", scenario=scn)
    return out


@pytest.fixture(scope="module")
def variants(tmp_path_factory):
    """The FMUs of other configurations several tests use: a valve-command export and a
    constant HTC."""
    d = tmp_path_factory.mktemp("fmu-variants")
    return {
        "valve": fmu_export.export(
            d / "valve.fmu", overrides={"scenario.clutch_control": "pressure-command"}
        ),
        "constant-htc": fmu_export.export(d / "c.fmu", overrides={"thermal.htc": 400.0}),
    }


@pytest.fixture(scope="module")
def runs():
    return {scn: cstsim.simulate(scn, rtol=TIGHT) for scn in ("gear-ramp", "cst-start")}


class Logger:
    """FMI logger callbacks that keep the messages (FMPy formats the varargs)."""

    def __init__(self):
        self.messages = []
        self.callbacks = fmi2CallbackFunctions()
        self.callbacks.logger = fmi2CallbackLoggerTYPE(self._log)
        self.callbacks.allocateMemory = fmpy_callbacks.allocateMemory
        self.callbacks.freeMemory = fmpy_callbacks.freeMemory
        from fmpy.logging import addLoggerProxy

        addLoggerProxy(ctypes.byref(self.callbacks))

    def _log(self, env, name, status, category, message):
        self.messages.append((status, message.decode()))

    def text(self):
        return "\n".join(m for _, m in self.messages)


# FMPy's native proxy, which formats the messages, keeps the last logger it was given
# in a global: one logger lives as long as the module, and each test starts it afresh
_LOGGER = Logger()


def fresh_logger() -> Logger:
    _LOGGER.messages.clear()
    return _LOGGER


def open_fmu(info, kind=FMU2Slave, name="a", logger=None, unzipped=None):
    md = read_model_description(str(info.path))
    unzipped = unzipped or extract(str(info.path))
    iface = md.coSimulation if kind is FMU2Slave else md.modelExchange
    f = kind(
        guid=md.guid,
        unzipDirectory=unzipped,
        modelIdentifier=iface.modelIdentifier,
        instanceName=name,
    )
    f.instantiate(callbacks=logger.callbacks if logger else None)
    vr = {v.name: v.valueReference for v in md.modelVariables}
    return f, vr, md


def start_cs(f, tol=TIGHT, sets=None, vr=None):
    f.setupExperiment(tolerance=tol, startTime=0.0)
    f.enterInitializationMode()
    for name, value in (sets or {}).items():
        f.setReal([vr[name]], [value])
    f.exitInitializationMode()


def cs_run(info, t_end, dt, starts=None, logger=None):
    """A Co-Simulation run with start values set in initialisation mode, as an importer's
    block parameters are; the outputs after every step, by name."""
    f, vr, _ = open_fmu(info, logger=logger)
    start_cs(f, sets=starts, vr=vr)
    rows = step_to(f, vr, 0.0, t_end, dt)
    f.terminate()
    f.freeInstance()
    return {c: rows[:, i] for i, c in enumerate(OUTPUTS)}


def step_to(f, vr, t0, t1, dt, record=True):
    """Communication steps t0 -> t1; the outputs at each point after the first."""
    refs = [vr[n] for n in OUTPUTS]
    rows = []
    n = int(round((t1 - t0) / dt))
    for k in range(n):
        f.doStep(t0 + k * dt, dt)
        if record:
            rows.append(f.getReal(refs))
    return np.array(rows)


def at_events(run, times):
    """Rows that fall on one of the run's events (to 1e-6 s).

    gear-ramp locks up at the very end of its ramp, at 40 s, which is also a
    row: there, a difference of 1e-9 s in the located event decides whether the
    row shows the state before or after the switch. Both are right, so such
    rows are not compared."""
    t = np.asarray(times, float)
    near = np.zeros(len(t), bool)
    for te, _ in run.events:
        near |= np.abs(t - te) < 1e-6
    return near


def deviation(reference, other, columns, skip=None):
    """Largest |difference| per column, relative to the column's largest |value|.

    Relative to the column's magnitude rather than point by point: speeds and
    torques pass through zero, where a pointwise ratio means nothing."""
    worst = {}
    for c in columns:
        a = np.asarray(reference[c], float)
        b = np.asarray(other[c], float)
        keep = np.ones(len(a), bool) if skip is None else ~skip
        scale = max(np.max(np.abs(a)), 1e-300)
        worst[c] = float(np.max(np.abs(a[keep] - b[keep])) / scale) if keep.any() else 0.0
    return worst


# ---- the package ------------------------------------------------------------------


@pytest.mark.parametrize("scn", ["gear-ramp", "cst-start"])
def test_fmpy_validate_finds_no_problem(built, scn):
    assert validate_fmu(str(built[scn].path)) == []


def test_one_table_gives_xml_and_adapter(built):
    # the value references, kinds and units of modelDescription.xml are the
    # ones the compiled adapter serves: both come from one list in the exporter
    with zipfile.ZipFile(built["cst-start"].path) as z:
        names = set(z.namelist())
        xml = ElementTree.fromstring(z.read("modelDescription.xml"))
        cfg = z.read("sources/cstsim_fmu_config.h").decode()
    assert "binaries/linux64/cst_start.so" in names  # named after the file
    assert {"sources/fmi2_cstsim.c", "sources/model.c", "sources/cstsim.h"} <= names
    assert "documentation/index.html" in names
    header = {int(m[1]): m[2] for m in re.finditer(r"\{(\d+)u, (CST_FMU_\w+),", cfg)}
    declared = {}
    for sv in xml.iter("ScalarVariable"):
        declared[int(sv.get("valueReference"))] = sv
    assert set(header) == set(declared)
    kinds = {
        "output": "CST_FMU_OUTPUT",
        "input": "CST_FMU_INPUT",
        "parameter": "CST_FMU_PARAM",
    }
    for vr, sv in declared.items():
        if sv.get("causality") in kinds:
            assert header[vr] == kinds[sv.get("causality")], sv.get("name")
    units = {u.get("name") for u in xml.iter("Unit")}
    used = {t.get("unit") for sv in declared.values() for t in sv if t.get("unit")}
    assert used <= units
    assert {"rad/s", "N.m", "Pa", "degC", "W"} <= used
    inputs = sorted(sv.get("name") for sv in declared.values() if sv.get("causality") == "input")
    assert inputs == ["ambient_temperature_in", "motor_speed_reference_in"]
    # the parameters of the set are tunable, with the set's values as start
    md = read_model_description(str(built["cst-start"].path))
    var = {v.name: v for v in md.modelVariables}
    assert var["clutch.friction_slope"].variability == "tunable"
    p = cstsim.load_parameter_set("cst-example").resolved()
    assert float(var["clutch.friction_slope"].start) == p["clutch.friction_slope"]
    assert var["clutch.lockup_model"].variability == "constant"


def test_the_shipped_sources_build_the_fmu_elsewhere(built, tmp_path):
    # what documentation/index.html tells a user on another platform to run
    with zipfile.ZipFile(built["cst-start"].path) as z:
        z.extractall(tmp_path, [n for n in z.namelist() if n.startswith("sources/")])
        doc = z.read("documentation/index.html").decode()
    assert "cc -shared -fPIC -O2 -std=c11 -I. -I&lt;fmi2 headers&gt; *.c -lm -o cst_start.so" in doc
    src = tmp_path / "sources"
    cmd = ["cc", "-shared", "-fPIC", "-O2", "-std=c11", "-Wall", "-Wextra", "-Wvla", "-Werror"]
    cmd += ["-I.", f"-I{fmu_export.fmi_headers()}", *sorted(p.name for p in src.glob("*.c"))]
    subprocess.run([*cmd, "-lm", "-o", "cst_start.so"], cwd=src, check=True)
    dll = ctypes.CDLL(str(src / "cst_start.so"))
    dll.fmi2GetVersion.restype = ctypes.c_char_p
    assert dll.fmi2GetVersion() == b"2.0"


def test_the_adapter_under_address_and_undefined_sanitizers(built, tmp_path, asan_options):
    # core/tests/test_fmu_adapter.c drives both interfaces, FMU state and refused
    # calls from C, built with the exported sources and the sanitizers
    with zipfile.ZipFile(built["cst-start"].path) as z:
        z.extractall(tmp_path, [n for n in z.namelist() if n.startswith("sources/")])
    src = tmp_path / "sources"
    driver = ROOT / "core" / "tests" / "test_fmu_adapter.c"
    cmd = [gcc(), *WARNINGS, *SANITIZE, "-I", str(src), "-I", str(fmu_export.fmi_headers())]
    cmd += [str(driver), *map(str, sorted(src.glob("*.c"))), "-lm", "-o", str(tmp_path / "drv")]
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0 and not proc.stderr.strip(), proc.stderr
    # the driver has 50 checks; fewer means it stopped early
    run_checks(tmp_path / "drv", {"ASAN_OPTIONS": asan_options, "UBSAN_OPTIONS": UBSAN_OPTIONS}, 50)


def test_guid_follows_content(built, tmp_path):
    # the description alone gives the GUID (no compiler); the built FMUs carry the same
    again = fmu_export.describe(tmp_path / "cst-start.fmu", scenario="cst-start")
    assert again.guid == built["cst-start"].guid  # a rebuild of the same content
    renamed = fmu_export.describe(tmp_path / "renamed.fmu", scenario="cst-start")
    assert renamed.guid != again.guid  # another modelIdentifier
    other = fmu_export.describe(
        tmp_path / "other.fmu", scenario="cst-start", overrides={"thermal.htc_scale": 0.9}
    )
    cs_only = fmu_export.describe(tmp_path / "cs.fmu", scenario="cst-start", interface="cs")
    guids = {built["cst-start"].guid, built["gear-ramp"].guid, other.guid, cs_only.guid}
    assert len(guids) == 4


# ---- agreement with cstsim run ---------------------------------------------------


def fmpy_vs_run(info, run, fmi_type, tol):
    """fmpy.simulate_fmu on the run's output grid; the deviation of every output from the
    run (rows on events left out, see at_events)."""
    df = run.timeseries
    res = simulate_fmu(
        str(info.path),
        fmi_type=fmi_type,
        stop_time=run.summary["duration"],
        output_interval=run.summary["scenario_settings"]["output_interval"],
        relative_tolerance=tol,
        record_events=False,
        output=OUTPUTS,
    )
    assert len(res) == len(df)
    np.testing.assert_allclose(res["time"], df["time"], rtol=0, atol=1e-9)
    return deviation(df, res, OUTPUTS, skip=at_events(run, df["time"]))


@pytest.mark.parametrize("scn", ["gear-ramp", "cst-start"])
def test_co_simulation_reproduces_cstsim_run(built, runs, scn):
    worst = fmpy_vs_run(built[scn], runs[scn], "CoSimulation", TIGHT)
    # the required bound; measured here: 3e-8 (gear-ramp), 2e-8 (cst-start)
    assert max(worst.values()) < 1e-6, {k: v for k, v in worst.items() if v >= 1e-6}


@pytest.mark.parametrize("scn", ["gear-ramp", "cst-start"])
def test_model_exchange_with_cvode_reproduces_cstsim_run(built, runs, scn):
    err = {tol: fmpy_vs_run(built[scn], runs[scn], "ModelExchange", tol) for tol in (1e-6, 1e-8)}
    # At rtol 1e-8 CVode's global error, measured: <= 1.1e-6 of each output's
    # range; the delayed HTC adds up to 6e-6, because its history is sampled
    # only where the importer completes steps (here every output interval).
    assert max(err[1e-8].values()) < 2e-5, err[1e-8]
    # and it is the solver's error: it shrinks with CVode's tolerance
    for c in ("omega_carrier", "disc_temperature", "clutch_heat"):
        assert err[1e-8][c] < err[1e-6][c], c
    # measured at CVode 1e-6: <= 1.5e-4 on any output (gear-ramp's clutch power), a few
    # 1e-6 on the temperature; 1e-3 leaves room for another CVode build
    assert err[1e-6]["disc_temperature"] < 1e-3


def test_an_input_step_matches_a_scenario_table(built):
    # the load steps from 400 to 300 N m at 20 s: as an FMU input set at the
    # communication point, and as a time table of the scenario
    scn = load_scenario("gear-ramp")
    step = Signal(np.array([0.0, 20.0, 20.0, 60.0]), np.array([400.0, 400.0, 300.0, 300.0]))
    run = cstsim.simulate(replace(scn, inputs={"load_torque": step}), rtol=TIGHT)
    f, vr, _ = open_fmu(built["gear-ramp"])
    start_cs(f)
    first = step_to(f, vr, 0.0, 20.0, 0.05)
    f.setReal([vr["load_torque_in"]], [300.0])
    # at 20 s the run's row shows the state after the step, as the FMU does
    # once the new input is set
    first[-1] = f.getReal([vr[n] for n in OUTPUTS])
    second = step_to(f, vr, 20.0, 60.0, 0.05)
    rows = np.vstack([first, second])
    f.terminate()
    f.freeInstance()
    df = run.timeseries.iloc[1:]
    fmu_rows = {c: rows[:, i] for i, c in enumerate(OUTPUTS)}
    worst = deviation(df, fmu_rows, OUTPUTS, skip=at_events(run, df["time"]))
    assert max(worst.values()) < 1e-6, worst
    assert abs(df["tau_load"].iloc[-1] - 300.0) < 1e-9


# ---- instances and state -----------------------------------------------------------


def test_two_instances_in_one_process_are_independent(built):
    info = built["gear-ramp"]
    unzipped = extract(str(info.path))
    a, vr, _ = open_fmu(info, name="a", unzipped=unzipped)
    b, _, _ = open_fmu(info, name="b", unzipped=unzipped)
    start_cs(a)
    start_cs(b, sets={"load_torque_in": 250.0, "thermal.htc_scale": 0.7}, vr=vr)
    ra, rb = [], []
    refs = [vr[n] for n in OUTPUTS]
    for k in range(600):  # interleaved steps
        a.doStep(k * 0.1, 0.1)
        b.doStep(k * 0.1, 0.1)
        ra.append(a.getReal(refs))
        rb.append(b.getReal(refs))
    for f in (a, b):
        f.terminate()
        f.freeInstance()
    alone, vr, _ = open_fmu(info, name="alone", unzipped=unzipped)
    start_cs(alone)
    solo = step_to(alone, vr, 0.0, 60.0, 0.1)
    alone.terminate()
    alone.freeInstance()
    assert np.array_equal(np.array(ra), solo)  # bit for bit: b left no trace in a
    rb = np.array(rb)
    assert np.all(rb[:, OUTPUTS.index("tau_load")] == 250.0)  # b runs its own input
    i = OUTPUTS.index("disc_temperature")  # gear-ramp heats the discs by 0.3 K only
    assert np.max(np.abs(rb[:, i] - solo[:, i])) > 0.1


@pytest.mark.parametrize("kind", ["cs", "me"])
def test_state_restore_continues_bit_identically(built, kind):
    info = built["cst-start"]
    refs_of = lambda vr: [vr[n] for n in OUTPUTS]  # noqa: E731
    if kind == "cs":
        f, vr, _ = open_fmu(info)
        start_cs(f)
        step_to(f, vr, 0.0, 30.0, 0.5, record=False)
        state = f.getFMUstate()
        first = step_to(f, vr, 30.0, 120.0, 0.5)
        step_to(f, vr, 120.0, 130.0, 0.5, record=False)  # wander off, then come back
        f.setFMUstate(state)
        second = step_to(f, vr, 30.0, 120.0, 0.5)
        f.freeFMUstate(state)
        assert np.array_equal(first, second)
    else:
        f, vr, _ = open_fmu(info, kind=FMU2Model)
        f.setupExperiment(startTime=0.0)
        f.enterInitializationMode()
        f.exitInitializationMode()
        f.newDiscreteStates()
        f.enterContinuousTimeMode()
        n = info.n_states
        x = np.empty(n)
        dx = np.empty(n)
        px = x.ctypes.data_as(ctypes.POINTER(ctypes.c_double))
        pdx = dx.ctypes.data_as(ctypes.POINTER(ctypes.c_double))

        def euler(t0, steps, h=1e-3):
            out = []
            for k in range(steps):  # explicit Euler: enough to exercise the state
                f.getContinuousStates(px, n)
                f.getDerivatives(pdx, n)
                f.setTime(t0 + (k + 1) * h)
                x_new = x + h * dx
                f.setContinuousStates(x_new.ctypes.data_as(ctypes.POINTER(ctypes.c_double)), n)
                f.completedIntegratorStep()
                out.append(f.getReal(refs_of(vr)))
            return np.array(out)

        euler(0.0, 2000)
        state = f.getFMUstate()
        first = euler(2.0, 1000)
        f.setFMUstate(state)
        second = euler(2.0, 1000)
        f.freeFMUstate(state)
        assert np.array_equal(first, second)
    f.terminate()
    f.freeInstance()


def test_serialised_state_continues_in_a_new_process(built, tmp_path):
    info = built["cst-start"]
    f, vr, _ = open_fmu(info)
    start_cs(f)
    step_to(f, vr, 0.0, 40.0, 0.5, record=False)  # mid-start: slipping, hot, ramping
    state = f.getFMUstate()
    blob = f.serializeFMUstate(state)
    f.freeFMUstate(state)
    here = step_to(f, vr, 40.0, 100.0, 0.5)
    f.terminate()
    f.freeInstance()
    (tmp_path / "state.bin").write_bytes(blob)
    script = textwrap.dedent(
        f"""
        import numpy as np
        from fmpy import extract, read_model_description
        from fmpy.fmi2 import FMU2Slave
        md = read_model_description({str(info.path)!r})
        f = FMU2Slave(guid=md.guid, unzipDirectory=extract({str(info.path)!r}),
                      modelIdentifier=md.coSimulation.modelIdentifier, instanceName="later")
        f.instantiate()
        f.setupExperiment(startTime=0.0)
        f.enterInitializationMode()
        f.exitInitializationMode()
        s = f.deSerializeFMUstate(open({str(tmp_path / "state.bin")!r}, "rb").read())
        f.setFMUstate(s)
        vr = {{v.name: v.valueReference for v in md.modelVariables}}
        refs = [vr[n] for n in {OUTPUTS!r}]
        rows = []
        for k in range(120):
            f.doStep(40.0 + k * 0.5, 0.5)
            rows.append(f.getReal(refs))
        np.save({str(tmp_path / "later.npy")!r}, np.array(rows))
        """
    )
    subprocess.run([sys.executable, "-c", script], check=True, timeout=120)
    later = np.load(tmp_path / "later.npy")
    assert np.array_equal(here, later)


# ---- errors ------------------------------------------------------------------------


def test_bad_calls_fail_loudly_with_a_message(built):
    info = built["gear-ramp"]
    log = fresh_logger()
    f, vr, _ = open_fmu(info, logger=log)
    with pytest.raises(FMICallException):
        f.getReal([vr["omega_ring"]])  # an output before initialisation
    assert "omega_ring is known only from fmi2EnterInitializationMode on" in log.text()
    start_cs(f)
    with pytest.raises(FMICallException):
        f.getReal([999999])
    assert "no variable has value reference 999999" in log.text()
    with pytest.raises(FMICallException):
        f.setReal([999999], [1.0])
    with pytest.raises(FMICallException):
        f.doStep(5.0, 0.1)  # the FMU is at 0
    assert "fmi2DoStep from 5" in log.text()
    with pytest.raises(FMICallException):
        f.setReal([vr["thermal.htc_delay"]], [2.0])  # fixes the state layout
    with pytest.raises(FMICallException):
        f.setReal([vr["omega_ring"]], [1.0])  # an output
    assert "omega_ring (value reference 3) is an output and cannot be set" in log.text()
    with pytest.raises(FMICallException):
        f.setReal([vr["load_torque_in"]], [float("nan")])
    assert "not finite" in log.text()
    # none of these spoiled the instance: it steps on
    f.setReal([vr["thermal.htc_scale"]], [0.8])  # tunable during the run
    f.doStep(0.0, 1.0)
    assert f.getReal([vr["thermal.htc_scale"]]) == [0.8]
    with pytest.raises(FMICallException):
        f.enterInitializationMode()  # wrong time
    assert "fmi2EnterInitializationMode may not be called while stepping" in log.text()
    f.terminate()
    f.freeInstance()


def test_a_wrong_guid_is_refused(built):
    md = read_model_description(str(built["gear-ramp"].path))
    f = FMU2Slave(
        guid="{00000000-0000-0000-0000-000000000000}",
        unzipDirectory=extract(str(built["gear-ramp"].path)),
        modelIdentifier=md.coSimulation.modelIdentifier,
        instanceName="x",
    )
    log = fresh_logger()
    with pytest.raises(Exception, match="instantiate"):
        f.instantiate(callbacks=log.callbacks)
    assert "does not match this FMU" in log.text()


def test_a_state_of_another_fmu_is_refused(built, tmp_path):
    a, vr, _ = open_fmu(built["gear-ramp"])
    start_cs(a)
    blob = a.serializeFMUstate(a.getFMUstate())
    log = fresh_logger()
    b, _, _ = open_fmu(built["cst-start"], logger=log)
    start_cs(b)
    with pytest.raises(FMICallException):
        b.deSerializeFMUstate(blob)
    assert "not a state of this FMU" in log.text()


# ---- the command --------------------------------------------------------------------


def test_cli_export_and_its_errors(tmp_path, capsys):
    out = tmp_path / "start.fmu"
    assert main(["fmu", "export", "--out", str(out), "--interface", "cs"]) == 0
    text = capsys.readouterr().out
    assert "Co-Simulation" in text and "Model Exchange" not in text
    assert "motor_speed_reference_in" in text
    assert validate_fmu(str(out)) == []
    md = read_model_description(str(out))
    assert md.coSimulation is not None and md.modelExchange is None

    assert main(["fmu", "export", "--out", str(tmp_path / "x.zip")]) == 2
    assert "a name ending in .fmu" in capsys.readouterr().err
    assert main(["fmu", "export", "--out", str(out), "--set", "clutch.area=-1"]) == 2
    assert "clutch.area" in capsys.readouterr().err


def test_export_names_what_it_needs():
    with pytest.raises(CstError, match="must be .cs., .me. or .both."):
        fmu_export.export("x.fmu", interface="fmi3")


def test_the_worked_example_runs(tmp_path, capsys):
    spec = importlib.util.spec_from_file_location("fmpy_example", EXAMPLE)
    example = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(example)
    assert example.main(["--out", str(tmp_path)]) == 0
    text = capsys.readouterr().out
    assert (tmp_path / "fmu-example.png").stat().st_size > 10_000
    fmu_peak, run_peak = map(float, re.search(r"([\d.]+) degC \(FMU\) vs ([\d.]+)", text).groups())
    # inputs held over 0.1 s steps vs interpolated: the peaks agree to the print
    assert abs(fmu_peak - run_peak) <= 0.01
    # the branch with the table's own HTC is the default start, continued from 10 s
    branch = float(re.search(r"HTC x 1\.0: peak ([\d.]+)", text).group(1))
    default = cstsim.simulate("cst-start").summary["peak_disc_temperature"]
    assert abs(branch - default) < 0.01


def test_fixed_parameters_set_before_initialisation_match_cstsim_run(built):
    # the HTC delay is fixed (it sizes the history), the HTC multiplier tunable:
    # both set in initialisation mode, as an importer's block parameters are
    sets = {"thermal.htc_delay": 3.0, "thermal.htc_scale": 0.85}
    run = cstsim.simulate("gear-ramp", rtol=TIGHT, overrides=sets)
    md = read_model_description(str(built["gear-ramp"].path))
    assert {v.name: v.variability for v in md.modelVariables}["thermal.htc_delay"] == "fixed"
    fmu_rows = cs_run(built["gear-ramp"], 60.0, 0.05, sets)
    df = run.timeseries.iloc[1:]
    worst = deviation(df, fmu_rows, OUTPUTS, skip=at_events(run, df["time"]))
    assert max(worst.values()) < 1e-6, worst
    default = cstsim.simulate("gear-ramp", rtol=TIGHT).timeseries.iloc[1:]
    assert np.max(np.abs(default["htc"] - df["htc"])) > 1.0  # the settings did matter


def test_model_exchange_refuses_a_parameter_that_removes_a_state(built):
    log = fresh_logger()
    f, vr, _ = open_fmu(built["cst-start"], kind=FMU2Model, logger=log)
    f.setupExperiment(startTime=0.0)
    f.enterInitializationMode()
    f.setReal([vr["thermal.htc_rise_time"], vr["thermal.htc_fall_time"]], [0.0, 0.0])
    with pytest.raises(FMICallException):
        f.exitInitializationMode()
    assert "states, the FMU declares" in log.text()


# ---- what an importer relies on ---------------------------------------------------------


@pytest.mark.parametrize(
    "scn, name, value",
    [
        ("cst-start", "thermal.ambient_temperature", 60.0),
        ("cst-start", "motor.speed", 140.0),
        ("gear-ramp", "load.torque", 800.0),
    ],
)
def test_a_parameter_behind_an_unset_input_acts_as_in_cstsim_run(built, scn, name, value):
    # ambient temperature, motor speed and load torque are also the start of an input:
    # while the importer leaves that input alone, the parameter decides, as in a run
    run = cstsim.simulate(scn, rtol=TIGHT, overrides={name: value}, duration=60.0)
    df = run.timeseries.iloc[1:]
    dt = run.summary["scenario_settings"]["output_interval"]
    fmu_rows = cs_run(built[scn], 60.0, dt, {name: value})
    worst = deviation(df, fmu_rows, OUTPUTS, skip=at_events(run, df["time"]))
    assert max(worst.values()) < 1e-6, worst
    default = cstsim.simulate(scn, rtol=TIGHT, duration=60.0).summary
    assert abs(run.summary["peak_disc_temperature"] - default["peak_disc_temperature"]) > 0.5


def test_an_input_set_by_the_importer_wins_over_its_parameter(built):
    starts = {"thermal.ambient_temperature": 60.0, "ambient_temperature_in": 30.0}
    rows = cs_run(built["cst-start"], 10.0, 0.5, starts)
    assert np.all(rows["ambient_temperature"] == 30.0)


def test_only_the_parameters_the_configuration_uses_are_exposed(built, variants):
    def names(info):
        return {v.name for v in read_model_description(str(info.path)).modelVariables}

    ramp = names(built["gear-ramp"])
    assert "controller.torque_kp" in ramp and "load.torque" in ramp
    assert not {"motor.speed_kp", "load.coulomb_torque", "controller.pressure_kp"} & ramp
    valve = names(variants["valve"])
    assert "clutch.piston_area" in valve and "pressure_command_in" in valve
    assert not {"controller.pressure_kp", "controller.ramp_time", "controller.fill_time"} & valve
    constant = names(variants["constant-htc"])
    assert "thermal.htc" in constant and "thermal.htc_map_scaling" not in constant


def test_gear_geometry_is_fixed_and_whole_numbers_are_integers(built):
    log = fresh_logger()
    f, vr, md = open_fmu(built["gear-ramp"], logger=log)
    var = {v.name: v for v in md.modelVariables}
    assert var["gearbox.ring_teeth"].type == "Integer"
    assert var["gearbox.ring_teeth"].variability == "fixed"
    assert var["gearbox.ring_inertia"].variability == "fixed"
    start_cs(f)
    f.doStep(0.0, 1.0)
    with pytest.raises(FMICallException):
        f.setInteger([vr["gearbox.ring_teeth"]], [90])
    with pytest.raises(FMICallException):
        f.setReal([vr["gearbox.ring_inertia"]], [70.0])
    assert "can be set only before initialisation" in log.text()
    f.doStep(1.0, 1.0)  # and the run goes on
    f.terminate()
    f.freeInstance()


def test_bad_values_are_refused_where_they_are_set(built):
    log = fresh_logger()
    f, vr, _ = open_fmu(built["cst-start"], logger=log)
    f.setupExperiment(startTime=0.0)
    f.enterInitializationMode()
    for name, value, says in [
        ("thermal.htc_scale", float("nan"), "must be finite"),
        ("gearbox.ring_inertia", -1.0, "must be > 0"),
    ]:
        with pytest.raises(FMICallException):
            f.setReal([vr[name]], [value])
        assert f"{name}" in log.text() and says in log.text(), log.text()
    assert f.getReal([vr["gearbox.ring_inertia"]]) == [60.0]  # the old value stays
    # a rule between parameters is reported at initialisation, and can be mended
    f.setReal([vr["clutch.inner_radius"]], [0.5])  # above the outer radius
    with pytest.raises(FMICallException):
        f.exitInitializationMode()
    assert "must be smaller than clutch.outer_radius" in log.text()
    f.setReal([vr["clutch.inner_radius"]], [0.30])
    f.exitInitializationMode()
    f.doStep(0.0, 1.0)
    f.terminate()
    f.freeInstance()


def test_the_table_edge_warning_reaches_the_importer(built, variants):
    log = fresh_logger()
    cs_run(built["cst-start"], 20.0, 0.5, logger=log)
    edge = [m for s, m in log.messages if "the edge of its grid" in m]
    assert len(edge) == 1 and log.messages[0][0] == 1  # once, as fmi2Warning
    log = fresh_logger()
    cs_run(variants["constant-htc"], 20.0, 0.5, logger=log)
    assert not log.messages


def test_model_structure_declares_the_direct_feedthrough(built):
    md = read_model_description(str(built["gear-ramp"].path))
    names = {v.name: v for v in md.modelVariables}
    deps = {u.variable.name: {d.name for d in u.dependencies} for u in md.outputs}
    states = {v.name for v in md.modelVariables if v.name.startswith("state.")}
    assert deps["omega_carrier"] == states  # a state: no input reaches it directly
    assert deps["disc_temperature"] == states
    assert deps["ambient_temperature"] == states | {"ambient_temperature_in"}
    assert "load_torque_in" in deps["tau_load"] and "load_torque_in" in deps["mesh_force"]
    # measured: an input set without a step changes what is declared, and only that
    f, vr, _ = open_fmu(built["gear-ramp"])
    start_cs(f)
    f.doStep(0.0, 20.0)
    before = dict(zip(OUTPUTS, f.getReal([vr[n] for n in OUTPUTS]), strict=True))
    f.setReal([vr["load_torque_in"]], [300.0])
    after = dict(zip(OUTPUTS, f.getReal([vr[n] for n in OUTPUTS]), strict=True))
    f.terminate()
    f.freeInstance()
    changed = {n for n in OUTPUTS if before[n] != after[n]}
    assert changed and all("load_torque_in" in deps[n] for n in changed), changed
    assert names["tau_load"].causality == "output"


def test_model_exchange_holds_the_ramp_at_zero_without_a_controller(variants):
    res = simulate_fmu(
        str(variants["valve"].path),
        fmi_type="ModelExchange",
        stop_time=120.0,
        output_interval=0.5,
        output=["ring_speed_reference"],
    )
    assert res["ring_speed_reference"].min() == 0.0


def test_fmpy_compiles_the_sources_by_their_declared_list(built, tmp_path):
    # <SourceFiles> lets a tool build the binary itself (FMPy with CMake here)
    path = tmp_path / "cst-start.fmu"
    path.write_bytes(built["cst-start"].path.read_bytes())
    subprocess.run(
        [sys.executable, "-m", "fmpy", "compile", str(path)],
        check=True,
        capture_output=True,
        timeout=300,
    )
    res = simulate_fmu(str(path), stop_time=100.0, output=["disc_temperature"])
    peak = cstsim.simulate("cst-start").summary["peak_disc_temperature"]
    assert abs(res["disc_temperature"].max() - peak) < 0.05  # 0.1 s samples of the peak


def test_export_without_a_compiler_says_so(tmp_path, monkeypatch):
    monkeypatch.setenv("CC", "no-such-cc")
    with pytest.raises(CstError, match="no C compiler: 'no-such-cc' was not found"):
        fmu_export.export(tmp_path / "x.fmu")
    monkeypatch.setenv("CC", "cc -O1")  # a compiler with flags, as CC often is
    assert fmu_export.export(tmp_path / "x.fmu").path.is_file()


# ---- hostile calls (issue 13): refused with a message, the instance unharmed ----------


def _fnv1a64(data: bytes) -> int:
    h = 14695981039346656037
    for b in data:
        h = ((h ^ b) * 1099511628211) & 0xFFFFFFFFFFFFFFFF
    return h


def _resign(blob: bytearray) -> bytearray:
    """The checksum of fmi2_state.c's header written again over changed bytes, so that
    the checks behind it are reached: FNV-1a over the header (checksum as zero) and
    the data; the checksum is the header's last 8 bytes, the data's size at byte 48."""
    size = int.from_bytes(blob[48:56], sys.byteorder)
    at = len(blob) - size - 8
    blob[at : at + 8] = bytes(8)
    blob[at : at + 8] = _fnv1a64(bytes(blob)).to_bytes(8, sys.byteorder)
    return blob


def _event_count_offset(blob: bytes) -> int:
    """The core's state ends with its event count k, k times and k kinds (12 bytes each)."""
    for k in range(1024):
        at = len(blob) - 4 - 12 * k
        if int.from_bytes(blob[at : at + 4], sys.byteorder, signed=True) == k:
            return at
    raise AssertionError("no event count found at the end of the state")


def _param_offset(blob: bytes) -> int:
    """The first parameter of the core's state: after its magic, version and counts."""
    size = int.from_bytes(blob[48:56], sys.byteorder)
    return len(blob) - size + 4 + 4 + 12


CORRUPTIONS = {
    # name: (change the bytes, re-sign the checksum, what the log must say)
    "a changed byte, checksum as saved": (
        lambda b: b.__setitem__(len(b) // 2, b[len(b) // 2] ^ 0x5A),
        False,
        "checksum does not match",
    ),
    "the guid's padding, checksum as saved": (
        lambda b: b.__setitem__(39, 0x41),
        False,
        "checksum does not match",
    ),
    "phase 1000": (
        lambda b: b.__setitem__(slice(56, 60), (1000).to_bytes(4, "little")),
        True,
        "phase",
    ),
    "phase -1": (lambda b: b.__setitem__(slice(56, 60), b"\xff\xff\xff\xff"), True, "phase"),
    "event count -1": (
        lambda b: b.__setitem__(
            slice(_event_count_offset(b), _event_count_offset(b) + 4), b"\xff\xff\xff\xff"
        ),
        True,
        "damaged",
    ),
    "event count 1000000": (
        lambda b: b.__setitem__(
            slice(_event_count_offset(b), _event_count_offset(b) + 4),
            (1000000).to_bytes(4, "little"),
        ),
        True,
        "damaged",
    ),
    "a parameter of NaN": (
        lambda b: b.__setitem__(
            slice(_param_offset(b), _param_offset(b) + 8), np.float64("nan").tobytes()
        ),
        True,
        "is needed here but not given; the instance is unchanged",
    ),
    "a parameter of 1e308": (
        lambda b: b.__setitem__(
            slice(_param_offset(b) + 8, _param_offset(b) + 16), np.float64(1e308).tobytes()
        ),
        True,
        "damaged",
    ),
}


@pytest.mark.skipif(sys.byteorder != "little", reason="the layout offsets are little-endian")
@pytest.mark.parametrize("how", list(CORRUPTIONS))
def test_a_corrupted_state_is_refused_and_the_instance_is_unchanged(built, how):
    change, resign, says = CORRUPTIONS[how]
    info = built["cst-start"]
    refs_of = lambda vr: [vr[n] for n in OUTPUTS]  # noqa: E731
    # the reference: 40 s, then on to 60 s without any restore
    f, vr, _ = open_fmu(info, name="reference")
    start_cs(f)
    step_to(f, vr, 0.0, 40.0, 0.5, record=False)
    reference = step_to(f, vr, 40.0, 60.0, 0.5)
    f.freeInstance()

    log = fresh_logger()
    f, vr, _ = open_fmu(info, logger=log)
    start_cs(f)
    step_to(f, vr, 0.0, 40.0, 0.5, record=False)
    at_40 = f.getReal(refs_of(vr))
    blob = bytearray(f.serializeFMUstate(f.getFMUstate()))
    change(blob)
    if resign:
        _resign(blob)
    with pytest.raises(FMICallException):
        f.setFMUstate(f.deSerializeFMUstate(bytes(blob)))
    assert says in log.text(), log.text()
    if resign:  # the same bytes given to fmi2SetFMUstate directly, past deserialisation
        blob_ok = bytearray(f.serializeFMUstate(f.getFMUstate()))
        assert blob_ok != blob
    # unchanged: the same outputs, a state can be taken and serialised, and the run
    # continues bit for bit as one that never saw the corrupted bytes
    assert f.getReal(refs_of(vr)) == at_40
    f.serializeFMUstate(f.getFMUstate())
    assert np.array_equal(step_to(f, vr, 40.0, 60.0, 0.5), reference)
    f.terminate()
    f.freeInstance()


def test_a_state_refused_by_the_core_leaves_the_instance_unchanged(built):
    """The checks of the core behind those of the adapter: a state whose header is
    whole but whose event count is damaged, handed to fmi2SetFMUstate itself (as an
    importer that kept the bytes in memory would)."""
    info = built["cst-start"]
    log = fresh_logger()
    f, vr, _ = open_fmu(info, logger=log)
    start_cs(f)
    step_to(f, vr, 0.0, 20.0, 0.5, record=False)
    good = f.getFMUstate()
    blob = bytearray(f.serializeFMUstate(good))
    at = _event_count_offset(blob)
    blob[at : at + 4] = (-1).to_bytes(4, "little", signed=True)
    _resign(blob)
    # the header's checks pass, the core refuses: deserialisation accepts the bytes
    bad = f.deSerializeFMUstate(bytes(blob))
    with pytest.raises(FMICallException):
        f.setFMUstate(bad)
    assert "event log" in log.text() and "unchanged" in log.text(), log.text()
    assert f.getReal([vr["disc_temperature"]])[0] > 0
    f.getFMUstate()  # reads dbp/ev_t: crashed once (a count written before its check)
    f.setFMUstate(good)
    f.doStep(20.0, 1.0)
    f.freeFMUstate(good)
    f.freeFMUstate(bad)
    f.terminate()
    f.freeInstance()


def test_nan_is_refused_for_every_real_at_every_phase(built):
    info = built["cst-start"]
    md = read_model_description(str(info.path))
    tunable = [
        v
        for v in md.modelVariables
        if v.causality == "parameter" and v.variability == "tunable" and v.type == "Real"
    ]
    inputs = [v for v in md.modelVariables if v.causality == "input"]
    assert tunable and inputs
    log = fresh_logger()
    f, vr, _ = open_fmu(info, logger=log)
    with pytest.raises(FMICallException):
        f.setupExperiment(startTime=float("nan"))
    assert "start time must be finite" in log.text()
    f.setupExperiment(startTime=0.0)
    f.enterInitializationMode()
    f.exitInitializationMode()
    for v in tunable + inputs:
        before = f.getReal([v.valueReference])
        for bad in (float("nan"), float("inf")):
            with pytest.raises(FMICallException):
                f.setReal([v.valueReference], [bad])
        assert f.getReal([v.valueReference]) == before, v.name
    for h in (float("inf"), float("nan"), 1e300, -1.0):
        with pytest.raises(FMICallException):
            f.doStep(0.0, h)
    with pytest.raises(FMICallException):  # 1e20 rad/s: beyond physical plausibility
        f.setReal([vr["motor_speed_reference_in"]], [1e20])
    assert "plausibility" in log.text()
    f.doStep(0.0, 1.0)  # none of it spoiled the instance
    f.terminate()
    f.freeInstance()


def test_a_step_beyond_the_step_budget_is_refused_at_once(built):
    """The HTC delay caps the solver's step (2 s here): a communication step of 1e5 s
    needs 5e4 of them, more than the FMU's budget of 1e4 per fmi2DoStep."""
    log = fresh_logger()
    f, vr, _ = open_fmu(built["cst-start"], logger=log)
    start_cs(f)
    f.doStep(0.0, 1.0)
    with pytest.raises(FMICallException):
        f.doStep(1.0, 1e5)
    assert "step budget" in log.text() and "HTC delay" in log.text(), log.text()
    f.freeInstance()


# ---- the belt ----------------------------------------------------------------------


def test_the_belt_channels_are_outputs_and_agree_with_cstsim_run(tmp_path):
    # an elastic belt of 5 elements per strand, the first 20 s of its start (the
    # breakaway and the first tension waves)
    over = {"belt.elements": 5}
    info = fmu_export.export(
        tmp_path / "belt.fmu", scenario="belt-3km-start", overrides=over, interface="cs"
    )
    names = {v.name for v in read_model_description(str(info.path)).modelVariables}
    channels = [f"belt.{c.name}" for c in BELT_OUTPUTS]
    assert set(channels) <= names
    run = cstsim.simulate("belt-3km-start", overrides=over, duration=20.0, rtol=TIGHT)
    res = simulate_fmu(
        str(info.path),
        fmi_type="CoSimulation",
        stop_time=20.0,
        output_interval=run.summary["scenario_settings"]["output_interval"],
        relative_tolerance=TIGHT,
        record_events=False,
        output=channels,
    )
    assert len(res) == len(run.belt.time)
    reference = {f"belt.{c.name}": run.belt[c.name] for c in BELT_OUTPUTS}
    worst = deviation(reference, res, channels, skip=at_events(run, run.belt.time))
    # the same core at the same tolerance, stepped to each communication point. Measured:
    # <= 8e-8 of each channel's range, but 4e-6 for the drive force just after the
    # clutch engages (5.3-5.9 s), where the force is the difference of two stiff element
    # forces k e and the restart at each point changes the steps; 1e-5 leaves room
    assert max(worst.values()) < 1e-5, {k: v for k, v in worst.items() if v >= 1e-5}
    assert max(v for k, v in worst.items() if k != "belt.drive_force") < 1e-6, worst


def test_a_rigid_belt_exposes_only_the_channels_it_computes(tmp_path):
    desc = fmu_export.describe(
        tmp_path / "rigid.fmu", scenario="belt-3km-start", overrides={"belt.elements": 0}
    )
    names = {v.name for v in desc.variables if v.kind == "belt_output"}
    # a rigid belt has tensions and speeds but no strain, take-up travel or works
    assert {"belt.t1", "belt.t2", "belt.slip_margin", "belt.belt_speed"} <= names
    assert not names & {"belt.strain_energy", "belt.takeup_position", "belt.damping_work"}
    none = fmu_export.describe(tmp_path / "none.fmu", scenario="cst-start")
    assert not [v for v in none.variables if v.kind == "belt_output"]


def test_every_unit_of_the_core_has_an_fmi_unit():
    # a unit missing here fails only the export of a configuration that uses it
    units = {i.unit for i in PARAMETERS.values()} | {c.unit for c in OUTPUTS_TABLE}
    units |= {c.unit for c in BELT_OUTPUTS} | {s.unit for s in SIGNALS.values()}
    assert not sorted(u for u in units if u and u not in fmu_export.UNITS)
