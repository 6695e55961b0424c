"""Thin Python handle on the C core (``cstsim._core``, built by cffi).

Everything physical happens in C; this module only moves numbers in and out.
The parameter, signal and output tables are read from the C library, so the
names here can never drift from the model.
"""

from __future__ import annotations

import math
import mmap
from dataclasses import dataclass

import numpy as np

from ._core import ffi, lib
from .errors import ParameterError, SolverError


def _str(p) -> str:
    return ffi.string(p).decode() if p != ffi.NULL else ""


@dataclass(frozen=True)
class ParamInfo:
    id: int
    name: str
    unit: str
    default: float
    needed_by: int
    check: int
    description: str
    tunable: bool  # may change during a run (cst_param_tunable)

    @property
    def section(self) -> str:
        return self.name.split(".", 1)[0]

    @property
    def is_count(self) -> bool:
        """A whole number >= 1 (teeth, discs)."""
        return self.check == lib.CST_CHECK_COUNT


@dataclass(frozen=True)
class Channel:
    id: int
    name: str
    unit: str
    description: str = ""


PARAMETERS: dict[str, ParamInfo] = {}
for _i in range(lib.cst_param_count()):
    _p = ParamInfo(
        _i,
        _str(lib.cst_param_name(_i)),
        _str(lib.cst_param_unit(_i)),
        float(lib.cst_param_default(_i)),
        int(lib.cst_param_needed_by(_i)),
        int(lib.cst_param_check(_i)),
        _str(lib.cst_param_description(_i)),
        bool(lib.cst_param_tunable(_i)),
    )
    PARAMETERS[_p.name] = _p

SIGNALS: dict[str, Channel] = {
    _str(lib.cst_signal_name(i)): Channel(
        i, _str(lib.cst_signal_name(i)), _str(lib.cst_signal_unit(i))
    )
    for i in range(lib.cst_signal_count())
}

OUTPUTS: list[Channel] = [
    Channel(
        i,
        _str(lib.cst_output_name(i)),
        _str(lib.cst_output_unit(i)),
        _str(lib.cst_output_description(i)),
    )
    for i in range(lib.cst_output_count())
]
OUTPUT_NAMES = [c.name for c in OUTPUTS]

# event functions an importer of the FMU's Model Exchange interface watches
EVENT_INDICATOR_COUNT = int(lib.cst_event_indicator_count())

# words accepted for enumerated parameters, and the C codes they stand for (the index
# of the word in the parameter table's words column)
ENUMS: dict[str, dict[str, int]] = {
    info.name: {
        _str(lib.cst_param_word(info.id, k)): k for k in range(lib.cst_param_word_count(info.id))
    }
    for info in PARAMETERS.values()
    if lib.cst_param_word_count(info.id) > 0
}

BATCH_RESULTS: list[Channel] = [
    Channel(i, _str(lib.cst_batch_name(i)), _str(lib.cst_batch_unit(i)))
    for i in range(lib.cst_batch_count())
]

DERIVED: list[Channel] = [
    Channel(
        i,
        _str(lib.cst_derived_name(i)),
        _str(lib.cst_derived_unit(i)),
        _str(lib.cst_derived_description(i)),
    )
    for i in range(lib.cst_derived_count())
]

# the belt's channels (load.model = belt, cstsim_belt.def): one row per output row, and
# its summary over the run
BELT_OUTPUTS: list[Channel] = [
    Channel(
        i,
        _str(lib.cst_belt_output_name(i)),
        _str(lib.cst_belt_output_unit(i)),
        _str(lib.cst_belt_output_description(i)),
    )
    for i in range(lib.cst_belt_output_count())
]
BELT_SUMMARY: list[Channel] = [
    Channel(
        i,
        _str(lib.cst_belt_summary_name(i)),
        _str(lib.cst_belt_summary_unit(i)),
        _str(lib.cst_belt_summary_description(i)),
    )
    for i in range(lib.cst_belt_summary_count())
]

CARRY_COUNT = int(lib.CST_CARRY_COUNT)  # thermal states a duty carries into the next start
CARRY_NAMES = ("separator", "htc", "disc_core", "pack_oil", "sump")
E_NONFINITE = int(lib.CST_E_NONFINITE)  # the status of a run whose state became NaN
BATCH_ERROR_WIDTH = 240  # bytes of a batch run's error message

EVENT_KINDS = {
    lib.CST_EV_LOCKUP: "lockup",
    lib.CST_EV_BREAKAWAY: "clutch breakaway",
    lib.CST_EV_CARRIER_START: "conveyor breakaway",
    lib.CST_EV_CARRIER_BACK: "conveyor runs back",
    lib.CST_EV_CARRIER_STOP: "conveyor stop",
    lib.CST_EV_SATURATION: "controller at limit",
    lib.CST_EV_DESATURATION: "controller off limit",
    lib.CST_EV_ENGAGE: "clutch engages",
    lib.CST_EV_DISENGAGE: "clutch disengages",
    lib.CST_EV_HTC_RISE: "HTC rising",
    lib.CST_EV_HTC_FALL: "HTC falling",
    lib.CST_EV_TIME: "breakpoint",
}


def _doubles(a) -> tuple[np.ndarray, object]:
    arr = np.ascontiguousarray(a, dtype=np.float64)
    return arr, ffi.from_buffer("double[]", arr)


def stop_on_interrupt() -> None:
    """Let Ctrl-C (SIGINT) stop the C core mid-run: a handler of the binding asks the
    core to stop (every solver checks at each step; a batch stops after its current
    run) and then calls Python's handler, so KeyboardInterrupt follows as usual. Any
    handler installed before stays in the chain. Clears an earlier stop request."""
    import signal
    import threading

    lib.cst_clear_stop()
    if threading.current_thread() is threading.main_thread():
        lib.cstpy_stop_on_signal(signal.SIGINT)


TERMINATED = [False]  # a SIGTERM arrived (stop_on_terminate)


def stop_on_terminate() -> None:
    """Let SIGTERM stop a run as Ctrl-C does (the command line's): the core stops at its
    next step and KeyboardInterrupt unwinds the Python stack, so that an output folder
    being written is discarded (:class:`~cstsim.files.RunOutput`) instead of left
    behind; :data:`TERMINATED` records that it was SIGTERM."""
    import signal
    import threading

    if threading.current_thread() is not threading.main_thread():
        return

    def on_term(signum, frame):
        TERMINATED[0] = True
        raise KeyboardInterrupt

    TERMINATED[0] = False
    signal.signal(signal.SIGTERM, on_term)
    lib.cstpy_stop_on_signal(signal.SIGTERM)


def clear_stop() -> None:
    """Forget a stop request (once the KeyboardInterrupt it came with is handled)."""
    lib.cst_clear_stop()


def _solver_error(message: str, rc: int) -> BaseException:
    """The exception for a failed core call: KeyboardInterrupt if it was stopped."""
    if rc == lib.CST_E_STOPPED:
        return KeyboardInterrupt()
    return SolverError(message)


def _row_buffer(n_rows: int, width: int):
    """An (n_rows, width) buffer of doubles, and ``release(k)``, which gives back the
    memory of its rows below row k once they are read: an anonymous private mapping,
    whose pages madvise(MADV_DONTNEED) frees (a plain array where that is missing)."""
    if not (hasattr(mmap, "MADV_DONTNEED") and hasattr(mmap, "MAP_PRIVATE")):
        return np.empty((n_rows, width)), lambda k: None
    row_bytes = width * 8
    mapping = mmap.mmap(-1, max(n_rows * row_bytes, 1), flags=mmap.MAP_PRIVATE)
    rows = np.frombuffer(mapping, dtype=np.float64, count=n_rows * width).reshape(n_rows, width)
    done = [0]  # bytes given back so far

    def release(k: int) -> None:
        end = k * row_bytes // mmap.PAGESIZE * mmap.PAGESIZE
        if end > done[0]:
            mapping.madvise(mmap.MADV_DONTNEED, done[0], end - done[0])
            done[0] = end

    return rows, release


class CoreModel:
    """One instance of the C model."""

    def __init__(self) -> None:
        ptr = lib.cst_create()
        if ptr == ffi.NULL:
            raise MemoryError("cst_create failed")
        self._m = ffi.gc(ptr, lib.cst_free)
        # followers on this model's belt (add_drive); a follower's rows of its master's
        # last run
        self.drives: list[CoreModel] = []
        self.drive_rows: np.ndarray | None = None
        # a follower's pulley channels of that run (the belt's channels at its pulley:
        # belt_speed, drive_force, t1, t2, slip_margin; the rest NaN), with ``belt``
        self.pulley_rows: np.ndarray | None = None

    # -- setup --------------------------------------------------------------
    def error(self) -> str:
        return _str(lib.cst_last_error(self._m))

    def set_param(self, name: str, value: float) -> None:
        lib.cst_set_param(self._m, PARAMETERS[name].id, float(value))

    def get_param(self, name: str) -> float:
        return float(lib.cst_get_param(self._m, PARAMETERS[name].id))

    def set_htc_table(self, force, speed, values) -> None:
        f, fp = _doubles(force)
        s, sp = _doubles(speed)
        v, vp = _doubles(np.asarray(values, dtype=float).reshape(len(f), len(s)))
        if lib.cst_set_htc_table(self._m, len(f), fp, len(s), sp, vp) != 0:
            raise ParameterError(self.error())

    def set_motor_curve(self, slip, torque, current=None) -> None:
        """The induction motor's torque-speed curve as points (used with motor.curve =
        table): slips from 0 to at least 1, torques [N*m] and optionally line currents
        [A] (cst_set_motor_curve); empty arrays remove it. A refused curve raises
        :class:`ParameterError` naming the point, as "motor.curve: point k, torque: ..."."""
        s, sp = _doubles(slip)
        t, tp = _doubles(torque)
        i, ip = _doubles(current) if current is not None else (None, ffi.NULL)
        if len(t) != len(s) or (i is not None and len(i) != len(s)):
            raise ParameterError(
                "motor.curve: the slips, torques and currents must be as many "
                f"({len(s)}, {len(t)} and {len(i) if i is not None else 0})"
            )
        if lib.cst_set_motor_curve(self._m, len(s), sp, tp, ip) != 0:
            raise ParameterError(self.error())

    def set_signal(self, name: str, t, v, interpolation: str = "linear") -> None:
        tt, tp = _doubles(t)
        vv, vp = _doubles(v)
        if len(tt) != len(vv):
            raise ParameterError(f"signal {name}: {len(tt)} times but {len(vv)} values")
        interp = lib.CST_INTERP_PREVIOUS if interpolation == "previous" else lib.CST_INTERP_LINEAR
        if lib.cst_set_signal(self._m, SIGNALS[name].id, len(tt), tp, vp, interp) != 0:
            raise ParameterError(self.error())

    def set_solver(self, rtol: float, max_step: float = 0.0, fixed_step: float = 0.0) -> None:
        if lib.cst_set_solver(self._m, rtol, max_step, fixed_step) != 0:
            raise ParameterError(f"solver settings: {self.error()}")

    def set_step_budget(self, max_steps: float) -> None:
        """The most solver steps one run or advance may take (the core's default is 1e7)."""
        if lib.cst_set_step_budget(self._m, max_steps) != 0:
            raise ParameterError(f"solver settings: {self.error()}")

    def param_used(self, name: str) -> bool:
        """Whether the current configuration (enumerations, given values) uses ``name``."""
        return bool(lib.cst_param_used(self._m, PARAMETERS[name].id))

    def validate(self, values_only: bool = False) -> list[tuple[str, str]]:
        """Every problem of the current setup, as (key, reason) pairs.

        With ``values_only`` only the values that are set are checked, not
        whether the configuration has everything it needs."""
        size = 1 << 16
        buf = ffi.new("char[]", size)
        flags = lib.CST_VALIDATE_VALUES_ONLY if values_only else 0
        n = lib.cst_validate(self._m, flags, buf, size)
        if n == 0:
            return []
        out = []
        for line in _str(buf).splitlines():
            key, _, reason = line.partition("\t")
            out.append((key, reason))
        return out

    # -- running ------------------------------------------------------------
    def initialize(self, t0: float = 0.0) -> None:
        rc = lib.cst_initialize(self._m, t0)
        if rc != 0:
            raise _solver_error(self.error(), rc)

    def add_drive(self, follower: CoreModel) -> None:
        """Attach ``follower`` (set up with its own parameters) as a drive on this model's
        elastic belt at its ``drive.position`` (cst_add_drive). It is initialised and run
        with this model; its rows of each run are its :attr:`drive_rows`."""
        if lib.cst_add_drive(self._m, follower._m) != 0:
            raise ParameterError(self.error())
        self.drives.append(follower)  # the core's pointer: kept alive with this model

    def run(self, t_end: float, dt_out: float, belt: bool = False):
        """Output rows from now to ``t_end`` every ``dt_out``; with ``belt`` also the
        belt's rows (:meth:`belt_width` values each), as a pair. Each follower drive's
        rows go to its :attr:`drive_rows`, and with ``belt`` its pulley's channels to its
        :attr:`pulley_rows`."""
        t_now = float(lib.cst_get_time(self._m))
        n_max = int(np.floor((t_end - t_now) / dt_out + 1e-9)) + 2
        rows = np.empty((n_max, len(OUTPUTS)))
        belt_rows = np.full((n_max, self.belt_width()), np.nan) if belt else None
        keep = ffi.from_buffer("double[]", belt_rows) if belt_rows is not None else ffi.NULL
        lib.cst_belt_set_rows(self._m, keep, n_max if belt_rows is not None else 0)
        for d in self.drives:
            d.drive_rows = np.full((n_max, len(OUTPUTS)), np.nan)
            lib.cst_drive_set_rows(d._m, ffi.from_buffer("double[]", d.drive_rows), n_max)
            d.pulley_rows = np.full((n_max, len(BELT_OUTPUTS)), np.nan) if belt else None
            pulley = ffi.from_buffer("double[]", d.pulley_rows) if belt else ffi.NULL
            lib.cst_belt_set_rows(d._m, pulley, n_max if belt else 0)
        n = ffi.new("int *")
        rc = lib.cst_run(self._m, t_end, dt_out, ffi.from_buffer("double[]", rows), n_max, n)
        if rc != 0:
            raise _solver_error(self.error(), rc)
        for d in self.drives:
            d.drive_rows = d.drive_rows[: n[0]] if d.drive_rows is not None else None
            d.pulley_rows = d.pulley_rows[: n[0]] if d.pulley_rows is not None else None
        if belt_rows is not None:
            return rows[: n[0]], belt_rows[: n[0]]
        return rows[: n[0]]

    def run_pieces(self, t0: float, t_end: float, dt_out: float, piece_rows: int):
        """:meth:`run`'s rows from :meth:`initialize` at ``t0`` to ``t_end``, handed over
        as the run reaches them: yields ``(first, rows)``, rows ``first`` onwards of the
        run, about ``piece_rows`` at a time. Each piece ends at an input table's time,
        where the solver stops in any case, so that the rows are one run's bit for bit
        (the core's cst_run_piece); a piece is valid until the next is asked for, and the
        memory of the rows handed over is given back, so that a long run holds a piece at
        a time. Should a piece not end where one run stops (CST_E_PIECE: a step began
        within the breakpoints' rounding before it), the model starts again and the whole
        run comes as one piece from row 0. No belt rows."""
        n_max = int(np.floor((t_end - t0) / dt_out + 1e-9)) + 2
        rows, release = _row_buffer(n_max, len(OUTPUTS))
        self.initialize(t0)
        lib.cst_belt_set_rows(self._m, ffi.NULL, 0)
        rc = lib.cst_run_begin(self._m, t_end, dt_out, ffi.from_buffer("double[]", rows), n_max)
        if rc != 0:
            raise _solver_error(self.error(), rc)
        n, done, given = ffi.new("int *"), ffi.new("int *"), 0
        try:
            while not done[0]:
                until = t0 + (given + piece_rows) * dt_out
                rc = lib.cst_run_piece(self._m, until, n, done)
                if rc == lib.CST_E_PIECE:
                    self.initialize(t0)
                    yield 0, self.run(t_end, dt_out)
                    return
                if rc != 0:
                    raise _solver_error(self.error(), rc)
                if n[0] > given:
                    yield given, rows[given : n[0]]
                    release(n[0])
                given = n[0]
        finally:
            lib.cst_run_end(self._m)  # the buffer goes with this generator

    # -- the belt (load.model = belt) ------------------------------------------
    def belt_profile_size(self) -> int:
        """Elements of the elastic belt's loop (2 belt.elements; 0 for a rigid belt)."""
        return int(lib.cst_belt_profile_size(self._m))

    def belt_width(self) -> int:
        """Values in one belt row: the channels, then a tension per element and a speed
        per node."""
        return len(BELT_OUTPUTS) + 2 * self.belt_profile_size()

    def belt_positions(self) -> tuple[np.ndarray, np.ndarray]:
        """Positions along the loop from the drive pulley [m]: of the elements' midpoints
        and of the nodes."""
        n = self.belt_profile_size()
        el, nodes = np.empty(n), np.empty(n)
        lib.cst_belt_positions(
            self._m, ffi.from_buffer("double[]", el), ffi.from_buffer("double[]", nodes)
        )
        return el, nodes

    def belt_summary(self) -> dict[str, float]:
        out = np.empty(len(BELT_SUMMARY))
        lib.cst_belt_get_summary(self._m, ffi.from_buffer("double[]", out))
        return {c.name: float(out[c.id]) for c in BELT_SUMMARY}

    def belt_outputs(self) -> np.ndarray:
        """The belt's row at the current time."""
        out = np.empty(self.belt_width())
        lib.cst_belt_get_outputs(self._m, ffi.from_buffer("double[]", out))
        return out

    def jacobian_structure(self) -> tuple[int, int, int, int]:
        """(border, coupling, lower, upper) of the solver's iteration matrix (see
        cst_jacobian_structure), all -1 where it is dense."""
        out = [ffi.new("int *") for _ in range(4)]
        lib.cst_jacobian_structure(self._m, *out)
        return int(out[0][0]), int(out[1][0]), int(out[2][0]), int(out[3][0])

    def set_carry(self, x) -> None:
        """The thermal states a duty carries into the next start (separator, HTC lag,
        friction-disc cores, pack oil, sump; NaN: the usual initial value), used by every
        later :meth:`initialize`; None clears them."""
        if x is None:
            lib.cst_set_carry(self._m, ffi.NULL)
            return
        xx = np.ascontiguousarray(x, dtype=np.float64)
        if xx.shape != (CARRY_COUNT,):
            raise ValueError(f"a carry has {CARRY_COUNT} values (got {xx.shape})")
        lib.cst_set_carry(self._m, ffi.from_buffer("double[]", xx))

    def carry(self) -> np.ndarray:
        """The current values of the carried states, NaN for those the configuration does
        not have (after :meth:`initialize`)."""
        x = np.empty(CARRY_COUNT)
        if lib.cst_get_carry(self._m, ffi.from_buffer("double[]", x)) != 0:
            raise SolverError("carried states asked before initialize")
        return x

    def groove_flow_htc(
        self,
        w_slip: float,
        applied_force: float,
        separator_temperature: float,
        inlet_temperature: float,
        face_mass_flow: float = math.nan,
    ) -> dict[str, float]:
        """The core's groove-flow HTC (docs/model.md, Cooling: C15-C29b) of one face
        with this model's grooves and oil (after :meth:`initialize`), for a face's oil
        mass flow (NaN: the set's lube flow at the inlet temperature shared by the
        faces): the groove term C_g h_g on the groove footprint, the slip term h_r, h on
        A_clutch before the stream limit, the Reynolds number and h_eff after it."""
        out = np.empty(5)
        rc = lib.cst_groove_flow_htc(
            self._m,
            face_mass_flow,
            w_slip,
            applied_force,
            separator_temperature,
            inlet_temperature,
            ffi.from_buffer("double[]", out),
        )
        if rc != 0:
            raise SolverError("groove-flow HTC asked of a model without grooves or initialize")
        keys = ("groove", "slip", "htc", "reynolds", "htc_effective")
        return dict(zip(keys, (float(v) for v in out), strict=True))

    def advance(self, t_target: float) -> None:
        rc = lib.cst_advance(self._m, t_target)
        if rc != 0:
            raise _solver_error(self.error(), rc)

    def set_input(self, name: str, value: float, smooth: bool = False) -> None:
        """Set input ``name`` to a constant ``value`` during a run (co-simulation).

        The signal must have been given (:meth:`set_signal`) before :meth:`initialize`.
        The new value is a discontinuity at the current time, which the modes follow,
        unless ``smooth``: then it is a point of a continuous input trajectory."""
        flags = lib.CST_INPUT_SMOOTH if smooth else 0
        if lib.cst_set_input(self._m, SIGNALS[name].id, float(value), flags) != 0:
            raise SolverError(self.error())

    def time(self) -> float:
        """The model's current time (NaN before :meth:`initialize`). [s]"""
        return float(lib.cst_get_time(self._m))

    def save_state(self) -> bytes:
        """The whole model, setup and run state, as bytes (for :meth:`restore_state`)."""
        size = lib.cst_state_size(self._m)
        buf = ffi.new("char[]", size)
        if lib.cst_state_save(self._m, buf, size) != 0:
            raise SolverError(self.error() or "cst_state_save failed")
        return bytes(ffi.buffer(buf, size))

    def restore_state(self, data: bytes) -> None:
        """Replace this model's setup and run state with one from :meth:`save_state`.

        The core checks the bytes before it writes into the model; a refused state
        raises :class:`~cstsim.errors.SolverError` with the core's reason."""
        buf = ffi.from_buffer("char[]", data)
        if lib.cst_state_restore(self._m, buf, len(data)) != 0:
            raise SolverError(f"cannot restore the model state: {self.error()}")

    def state_names(self) -> list[str]:
        """Names of the continuous states, in the order of the state vector (after
        :meth:`initialize`)."""
        return [_str(lib.cst_state_name(self._m, i)) for i in range(lib.cst_state_count(self._m))]

    def state(self) -> np.ndarray:
        y = np.empty(lib.cst_state_count(self._m))
        lib.cst_get_state(self._m, ffi.from_buffer("double[]", y))
        return y

    def state_nominals(self) -> np.ndarray:
        """Each state's nominal magnitude (the solver's scale: atol = rtol x nominal)."""
        out = np.empty(lib.cst_state_count(self._m))
        if lib.cst_get_state_nominals(self._m, ffi.from_buffer("double[]", out)) != 0:
            raise SolverError(self.error())
        return out

    def derivatives(self, t: float, y) -> np.ndarray:
        """dy/dt at (t, y) in the current discrete modes."""
        yy, yp = _doubles(y)
        f = np.empty_like(yy)
        if lib.cst_eval_derivatives(self._m, t, yp, ffi.from_buffer("double[]", f)) != 0:
            raise SolverError(self.error())
        return f

    def jacobian(self, t: float, y) -> np.ndarray:
        """The analytic Jacobian df/dy at (t, y) in the current discrete modes (rows:
        the rates, columns: the states), where the configuration has one, whichever
        Jacobian :meth:`set_jacobian` gives the solver (a configuration without one
        raises :class:`~cstsim.errors.SolverError`)."""
        yy, yp = _doubles(y)
        jac = np.empty((yy.size, yy.size))
        if lib.cst_eval_jacobian(self._m, t, yp, ffi.from_buffer("double[]", jac)) != 0:
            raise SolverError(self.error())
        return jac

    def jacobian_is_analytic(self) -> bool:
        """Whether the solver takes the analytic Jacobian (after :meth:`initialize`):
        the configuration has one and :meth:`set_jacobian` did not ask for differences."""
        return bool(lib.cst_jacobian_is_analytic(self._m))

    def set_jacobian(self, how: str) -> None:
        """``"auto"``: the analytic Jacobian where the configuration has one, else finite
        differences; ``"differences"``: finite differences always."""
        codes = {"auto": lib.CST_JACOBIAN_AUTO, "differences": lib.CST_JACOBIAN_DIFFERENCES}
        if how not in codes:
            raise ParameterError(f"jacobian: 'auto' or 'differences', got {how!r}")
        lib.cst_set_jacobian(self._m, codes[how])

    def outputs(self) -> np.ndarray:
        out = np.empty(len(OUTPUTS))
        lib.cst_get_outputs(self._m, ffi.from_buffer("double[]", out))
        return out

    def stats(self) -> dict:
        s = ffi.new("cst_stats *")
        lib.cst_get_stats(self._m, s)
        return {
            "steps": int(s.steps),
            "rejected_steps": int(s.rejected),
            "rhs_evaluations": int(s.rhs_evals),
            "jacobian_evaluations": int(s.jac_evals),
            "lu_decompositions": int(s.lu_decomps),
            "state_events": int(s.events),
            "time_events": int(s.time_events),
            "wall_time": float(s.wall_time),
        }

    def summary(self) -> dict:
        s = ffi.new("cst_summary *")
        lib.cst_get_summary(self._m, s)
        return {name: float(getattr(s, name)) for name in dir(s)}

    def derived(self) -> dict[str, float]:
        """The quantities the core derives from the parameters (cstsim_derived.def:
        effective radius, touch-point pressure, ...), after :meth:`initialize`; NaN where
        the configuration does not use one."""
        out = np.empty(len(DERIVED))
        if lib.cst_get_derived(self._m, ffi.from_buffer("double[]", out)) != 0:
            raise SolverError(self.error() or "derived quantities asked before initialize")
        return {c.name: float(out[c.id]) for c in DERIVED}

    def batch_results(self) -> dict[str, float]:
        """This finished run's results as a batch row has them (``BATCH_RESULTS``: NaN
        where the run has none), of a master or of a follower drive."""
        out = np.empty(len(BATCH_RESULTS))
        if lib.cst_batch_results(self._m, ffi.from_buffer("double[]", out)) != 0:
            raise SolverError(self.error() or "batch results asked before initialize")
        return {c.name: float(out[c.id]) for c in BATCH_RESULTS}

    def batch_run(self, t_end: float, param_ids, values, series_ids=(), n_samples: int = 0):
        """Runs of this set-up model (left unchanged) from t = 0 to ``t_end``, run r with
        parameter ``param_ids[j]`` at ``values[r, j]``: (results runs x BATCH_RESULTS,
        status per run, error message per run, series runs x n_samples x len(series_ids)
        or None)."""
        values = np.ascontiguousarray(values, dtype=np.float64)
        n = values.shape[0]
        ids = ffi.new("int[]", list(param_ids) or [0])
        out = np.empty((n, len(BATCH_RESULTS)))
        status = np.empty(n, dtype=np.intc)
        errors = ffi.new("char[]", max(n, 1) * BATCH_ERROR_WIDTH)
        sids = list(series_ids)
        ser = np.empty((n, n_samples, len(sids))) if sids else np.empty(1)
        # the buffers stay referenced here while the C core writes into them
        c_values = ffi.from_buffer("double[]", values) if values.size else ffi.NULL
        c_out = ffi.from_buffer("double[]", out)
        c_status = ffi.from_buffer("int[]", status)
        c_sids = ffi.new("int[]", sids or [0])
        c_ser = ffi.from_buffer("double[]", ser)
        spec = ffi.new(
            "cst_batch_spec *",
            {
                "tmpl": self._m,
                "t0": 0.0,
                "t_end": t_end,
                "n_runs": n,
                "n_vary": len(param_ids),
                "param_ids": ids,
                "values": c_values,
                "results": c_out,
                "status": c_status,
                "errors": errors,
                "err_stride": BATCH_ERROR_WIDTH,
                "n_series": len(sids),
                "series_ids": c_sids,
                "n_samples": n_samples if sids else 0,
                "series": c_ser,
                "progress": ffi.NULL,
            },
        )
        rc = lib.cst_batch_run(spec)
        if rc == lib.CST_E_STOPPED:
            raise KeyboardInterrupt
        if rc < 0:
            raise SolverError(f"the batch was refused (code {rc}): {self.error()}")
        msgs = [
            ffi.string(errors + i * BATCH_ERROR_WIDTH).decode(errors="replace") for i in range(n)
        ]
        return out, status, msgs, ser if sids else None

    # -- replay relations (thesis Ch. 7), on the set's values; no initialisation needed
    def replay_kinematics(self, motor_speed, output_speed) -> tuple[np.ndarray, ...]:
        """(omega_sun, omega_carrier, omega_ring) from measured speeds (Eqs. 3.2, 6.1);
        None if the gearbox parameters are missing."""
        wm, pm = _doubles(motor_speed)
        wo, po = _doubles(output_speed)
        outs = [np.empty_like(wm) for _ in range(3)]
        ptrs = [ffi.from_buffer("double[]", o) for o in outs]
        if lib.cst_replay_kinematics(self._m, len(wm), pm, po, *ptrs) != 0:
            raise ParameterError(
                "the replay needs the gearbox parameters (teeth, ring radius) in the set"
            )
        return tuple(outs)

    def replay_torques(
        self, input_power, motor_speed, bias=None, ring_accel=None
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(tau_in, tau_clutch, tau_load) from the input power (Eqs. 7.1-7.5); with
        ``ring_accel`` the clutch torque carries the ring's -J_R dw_R/dt (Eq. 3.8)."""
        p, pp = _doubles(input_power)
        _, pw = _doubles(motor_speed)
        pb = _doubles(bias)[1] if bias is not None else ffi.NULL
        pa = _doubles(ring_accel)[1] if ring_accel is not None else ffi.NULL
        outs = [np.empty_like(p) for _ in range(3)]
        ptrs = [ffi.from_buffer("double[]", o) for o in outs]
        if lib.cst_replay_torques(self._m, len(p), pp, pw, pb, pa, *ptrs) != 0:
            raise ParameterError(
                "the replay needs the gearbox parameters (teeth, ring radius) in the set"
            )
        return outs[0], outs[1], outs[2]

    def replay_viscous_input_torque(self) -> float:
        """tau_visc,max at the motor (Eqs. 7.6, 7.7); NaN if the gearbox is unset."""
        return float(lib.cst_replay_viscous_input_torque(self._m))

    def events(self) -> list[tuple[float, str]]:
        out = []
        t = ffi.new("double *")
        k = ffi.new("int *")
        for i in range(lib.cst_event_count(self._m)):
            lib.cst_event_get(self._m, i, t, k)
            out.append((float(t[0]), EVENT_KINDS.get(int(k[0]), str(k[0]))))
        return out


def gearbox_accelerations(inertias, radii, torques) -> tuple[float, float, float, float]:
    """(dw_S/dt, dw_C/dt, dw_R/dt, F) of the planetary stage, Eq. 3.9 (see
    :func:`cstsim.gearbox.accelerations`)."""
    J = ffi.new("double[3]", [float(x) for x in inertias])
    tau = ffi.new("double[3]", [float(x) for x in torques])
    out = ffi.new("double[4]")
    r_sun, r_ring = (float(x) for x in radii)
    if lib.cst_gearbox_accelerations(J, r_sun, r_ring, tau, out) != 0:
        raise ValueError("inertias and radii must all be > 0")
    return out[0], out[1], out[2], out[3]


def gearbox_lossy_accelerations(
    inertias, radii, torques, mesh_loss: float, sun_speed: float
) -> tuple[float, float, float, float, float]:
    """(dw_S/dt, dw_C/dt, dw_R/dt, F, P_mesh) of the planetary stage with mesh and bearing
    losses (C39; see :func:`cstsim.gearbox.accelerations`)."""
    J = ffi.new("double[3]", [float(x) for x in inertias])
    tau = ffi.new("double[3]", [float(x) for x in torques])
    out = ffi.new("double[5]")
    r_sun, r_ring = (float(x) for x in radii)
    rc = lib.cst_gearbox_lossy_accelerations(
        J, r_sun, r_ring, tau, float(mesh_loss), float(sun_speed), out
    )
    if rc != 0:
        raise ValueError("inertias and radii must all be > 0 and the mesh loss >= 0")
    return out[0], out[1], out[2], out[3], out[4]


def effective_radius(outer_radius: float, inner_radius: float) -> float:
    """Effective friction radius, thesis Eq. 4.5. [m]"""
    return float(lib.cst_effective_radius(outer_radius, inner_radius))


def effusivity_split(k_steel, rho_steel, c_steel, k_lining, rho_lining, c_lining) -> float:
    """The share of frictional heat entering the separators, e_s/(e_s + e_l) with
    e = sqrt(k rho c) (docs/model.md section 11, C4). [-]"""
    return float(
        lib.cst_effusivity_split(k_steel, rho_steel, c_steel, k_lining, rho_lining, c_lining)
    )


def ring_speed_reference(
    times, w_free, ramp_start, ramp_time, pretension_speed=0.0, pretension_time=0.0, shape=0
) -> np.ndarray:
    """The core's ring-speed reference of a start at each of ``times`` (docs/model.md
    section 6): the ramp a run with these controller settings follows; ``shape`` is the
    code of controller.ramp_shape. [rad/s]"""
    t = np.atleast_1d(np.asarray(times, dtype=float))
    return np.array(
        [
            lib.cst_ring_speed_reference(
                w_free, ramp_start, ramp_time, pretension_speed, pretension_time, shape, x
            )
            for x in t
        ]
    )


def viscous_drag_from_oil(
    friction_surfaces, kinematic_viscosity, oil_density, outer_radius, inner_radius, plate_clearance
) -> float:
    """Viscous drag coefficient beta_v from oil data, thesis Eqs. 4.7-4.8. [N m s]"""
    return float(
        lib.cst_viscous_drag_from_oil(
            friction_surfaces,
            kinematic_viscosity,
            oil_density,
            outer_radius,
            inner_radius,
            plate_clearance,
        )
    )
