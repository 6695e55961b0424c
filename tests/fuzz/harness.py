"""Running fuzz cases of the command line in-process, in forked workers.

A family of cases is a function ``make(seed) -> Case``. :func:`run_family` forks
a worker that builds and runs the cases one after the other with
``cstsim.cli.main(argv)`` in-process (the interpreter is already warm, so a
case costs what the product costs), and reports each case over a pipe. The
parent watches the clock: a case that does not finish within its timeout is a
hang (a Python-level alarm first, which gives the frame it hung in; a SIGKILL
of the worker if it is stuck in C, with the Python frames faulthandler dumped),
and a worker that dies is a crash of that case. The next worker goes on with
the next seed, so neither a hang nor a crash stops the family.

Every case is checked for: an exception escaping ``main`` other than
SystemExit, "Traceback" in stderr, a hang, a crash, the exit-2 message format
(every line starts with ``error:``), NaN, inf and absurd magnitudes in the
output files and stdout of a run that exits 0, text that must not be quoted
(file contents), and files written outside the case's folder.
"""

from __future__ import annotations

import ctypes
import faulthandler
import gc
import io
import json
import math
import os
import re
import resource
import select
import shutil
import signal
import sys
import time
import traceback
import warnings
from collections import Counter
from collections.abc import Callable
from contextlib import redirect_stderr, redirect_stdout
from dataclasses import dataclass, field
from pathlib import Path

CASE_TIMEOUT = 1.5  # CPU s: a case using more is a hang (normal cases use < 0.2 s)
PLOT_TIMEOUT = 10.0  # s, for a case that draws its figures for real (about 1-3 s here)
KILL_AFTER = 0.3  # CPU s past the timeout: the worker is stuck in C and is killed
FAST_KILL = 0.3  # CPU s: the timeout of a case whose mutation class hung twice already
WALL_FACTOR = 6  # a case that takes this many times its timeout in wall-clock time (without
WALL_MIN = 15.0  # using CPU: blocked, asleep) is a hang too, after WALL_MIN s at least
MEMORY_HEADROOM = 3 << 30  # bytes of address space a worker may add to the parent's
ABSURD = 1e30  # a finite output beyond this is not a physical result of this model

# findings that make a family fail; the others are recorded and listed only
FAILING = {
    "nan-ok",
    "ok-refused",
    "corrupt-accepted",
    "traceback",
    "traceback-text",
    "hang",
    "crash",
    "nan-output",
    "absurd-output",
    "exit2-format",
    "leak",
    "stray-write",
    "harness",
}


class CaseTimeout(BaseException):
    """Raised by the per-case alarm (a BaseException: product code catching
    Exception does not swallow it)."""


@dataclass
class Case:
    family: str
    seed: int
    argv: list[str]  # "{d}" stands for the case's folder
    desc: str  # what was mutated, for the reproducer
    kind: str = ""  # the mutation's class: hangs of one class count as one finding
    files: dict[str, bytes] = field(default_factory=dict)  # case-relative path -> content
    # "draw": real PNGs; "figures": the figures are built but Figure.savefig writes a
    # stub (drawing is most of their cost); "fake": pyplot.subplots gives stand-ins
    # that accept every call (building axes is the rest)
    plot: str = "figures"
    timeout: float = CASE_TIMEOUT
    forbid: tuple[str, ...] = ()  # text that must appear in no message nor output
    readonly: tuple[str, ...] = ()  # case-relative folders made read-only
    cwd_writes: bool = False  # the case writes into the current folder on purpose
    cwd: str = ""  # case-relative folder to run in (default: the worker's folder)
    # case-relative folder every output must be in: any other new file in the case's
    # folder is a stray write (names taken from file contents, ../ in options)
    outputs_in: str = ""
    inspect: tuple[str, ...] = ()  # case-relative paths reported after the run
    symlinks: dict[str, str] = field(default_factory=dict)  # link -> target ("{d}" allowed)


# -- in-process call ------------------------------------------------------------------

_armed = False


def _alarm(signum, frame):
    if _armed:
        raise CaseTimeout()


def short_path(filename: str) -> str:
    """``.../src/cstsim/units.py`` -> ``cstsim/units.py``; other files by their last parts."""
    parts = Path(filename).parts
    if "cstsim" in parts:
        i = len(parts) - 1 - parts[::-1].index("cstsim")
        return "/".join(parts[i:])
    if "site-packages" in parts:
        i = parts.index("site-packages")
        return "/".join(parts[i + 1 :])
    return "/".join(parts[-2:])


def is_product(filename: str) -> bool:
    parts = Path(filename).parts
    return "cstsim" in parts and "tests" not in parts


def frames_of(tb) -> list[tuple[str, int, str]]:
    """(file, line, function) of every frame, without reading source lines (a
    RecursionError has a thousand)."""
    out = []
    while tb is not None:
        code = tb.tb_frame.f_code
        out.append((code.co_filename, tb.tb_lineno, code.co_name))
        tb = tb.tb_next
    return out


def innermost(frames: list[tuple[str, int, str]]) -> tuple[str, str]:
    """(innermost cstsim frame as file:function, innermost frame of all)."""
    mine = [f for f in frames if is_product(f[0])]
    own = f"{short_path(mine[-1][0])}:{mine[-1][2]}" if mine else "(no cstsim frame)"
    last = f"{short_path(frames[-1][0])}:{frames[-1][2]}" if frames else ""
    return own, last


def exc_name(e: BaseException) -> str:
    t = type(e)
    mod = t.__module__
    return t.__qualname__ if mod == "builtins" else f"{mod}.{t.__qualname__}"


class _Capabilities:
    """Dropping CAP_DAC_OVERRIDE and CAP_DAC_READ_SEARCH from the effective set, so
    that a folder with mode 0555 is read-only for root too (the workers run as root
    here); restored after the case."""

    class _Hdr(ctypes.Structure):
        _fields_ = [("version", ctypes.c_uint32), ("pid", ctypes.c_int)]

    class _Data(ctypes.Structure):
        _fields_ = [
            ("effective", ctypes.c_uint32),
            ("permitted", ctypes.c_uint32),
            ("inheritable", ctypes.c_uint32),
        ]

    def __init__(self):
        self.libc = ctypes.CDLL(None, use_errno=True)
        self.saved = None

    def drop(self) -> None:
        if os.geteuid() != 0:
            return
        h, d = self._Hdr(0x20080522, 0), (self._Data * 2)()
        if self.libc.capget(ctypes.byref(h), d) != 0:
            return
        self.saved = d[0].effective
        d[0].effective &= ~((1 << 1) | (1 << 2))
        self.libc.capset(ctypes.byref(h), d)

    def restore(self) -> None:
        if self.saved is None:
            return
        h, d = self._Hdr(0x20080522, 0), (self._Data * 2)()
        self.libc.capget(ctypes.byref(h), d)
        d[0].effective = self.saved
        self.libc.capset(ctypes.byref(h), d)
        self.saved = None


_CAPS: _Capabilities | None = None


def call_main(argv: list[str], timeout: float, drop_dac: bool = False) -> dict:
    """Run ``cstsim.cli.main(argv)`` with captured output and an alarm after ``timeout``
    s of CPU time (CPU, not wall-clock: the machine is shared, and a busy neighbour must
    not turn a slow case into a hang)."""
    global _armed, _CAPS
    from doors import cli_main

    out, err = io.StringIO(), io.StringIO()
    res: dict = {"rc": None}
    old = signal.signal(signal.SIGPROF, _alarm)
    if drop_dac:
        _CAPS = _CAPS or _Capabilities()
        _CAPS.drop()
    t0 = time.perf_counter()
    try:
        with (
            redirect_stdout(out),
            redirect_stderr(err),
            warnings.catch_warnings(record=True) as caught,
        ):
            warnings.simplefilter("default")
            try:
                _armed = True
                signal.setitimer(signal.ITIMER_PROF, timeout)
                try:
                    rc = cli_main(argv)
                finally:
                    _armed = False
                    signal.setitimer(signal.ITIMER_PROF, 0)
                res["rc"] = rc
                if not isinstance(rc, int):
                    res["rc_type"] = type(rc).__name__
            except SystemExit as e:
                code = e.code
                if code is None:
                    res["rc"] = 0
                elif isinstance(code, int):
                    res["rc"] = code
                else:
                    print(code, file=sys.stderr)
                    res["rc"] = 1
            except CaseTimeout as e:
                frames = frames_of(e.__traceback__)
                own, last = innermost(frames)
                res["hang"] = {"where": own, "last": last, "how": "alarm"}
            except BaseException as e:  # noqa: BLE001 - that is what is looked for
                frames = frames_of(e.__traceback__)
                own, last = innermost(frames)
                res["exc"] = {
                    "type": exc_name(e),
                    "message": str(e)[:400],
                    "where": own,
                    "last": last,
                    "tb": "".join(traceback.format_exception(e, limit=-8))[-3000:],
                }
        res["warnings"] = [f"{w.category.__name__}: {str(w.message)[:200]}" for w in caught]
    except CaseTimeout:
        res.setdefault("hang", {"where": "(harness)", "last": "", "how": "alarm"})
    finally:
        _armed = False
        signal.setitimer(signal.ITIMER_PROF, 0)
        signal.signal(signal.SIGPROF, old)
        if drop_dac and _CAPS:
            _CAPS.restore()
    res["elapsed"] = time.perf_counter() - t0
    res["stdout"] = out.getvalue()
    res["stderr"] = err.getvalue()
    return res


# -- output checks --------------------------------------------------------------------

BAD_WORD = re.compile(r"(?<![\w.])[-+]?(?:nan|inf|infinity)(?![\w(])", re.I)
BIG_EXP = re.compile(r"\d[eE]\+?(?:3[1-9]|[4-9]\d|\d{3,})(?!\w)")


def _maybe_bad(text: str) -> bool:
    low = text.lower()
    return "nan" in low or "inf" in low


def _maybe_big(text: str) -> bool:
    return "e+" in text or "E+" in text or re.search(r"\d[eE][1-9]\d", text) is not None


TEXT_SUFFIXES = {".csv", ".json", ".toml", ".md", ".html", ".txt", ".tsv"}


def _cell_column(text: str, pos: int) -> tuple[int, str]:
    """Line number and column name of the cell at ``pos`` of a CSV text."""
    line_start = text.rfind("\n", 0, pos) + 1
    lineno = text.count("\n", 0, pos) + 1
    col = text.count(",", line_start, pos)
    header = ""
    for ln in text.splitlines():
        if ln and not ln.startswith("#"):
            header = ln
            break
    names = header.split(",")
    return lineno, names[col].strip() if col < len(names) else f"column {col + 1}"


def _walk_json(obj, path=""):
    if isinstance(obj, dict):
        for k, v in obj.items():
            yield from _walk_json(v, f"{path}.{k}" if path else str(k))
    elif isinstance(obj, list):
        for v in obj:
            yield from _walk_json(v, f"{path}[]")
    else:
        yield path, obj


def _nan_constant(token: str) -> float:
    """json.loads reads NaN, Infinity and -Infinity (not JSON) as non-finite floats."""
    return math.nan if token == "NaN" else math.inf if token == "Infinity" else -math.inf


def scan_outputs(folder: Path) -> list[dict]:
    """NaN, inf and absurd numbers in the text files below ``folder``."""
    hits: list[dict] = []
    if not folder.exists():
        return hits
    for p in sorted(folder.rglob("*")):
        if p.is_symlink() or not p.is_file() or p.suffix.lower() not in TEXT_SUFFIXES:
            continue
        rel = str(p.relative_to(folder))
        try:
            text = p.read_text(errors="replace")
        except OSError:
            continue
        if p.suffix == ".json":
            try:
                obj = json.loads(text, parse_constant=_nan_constant)
            except ValueError as exc:
                hits.append({"file": rel, "what": "unreadable", "where": str(exc)[:80]})
                continue
            for path, v in _walk_json(obj):
                if isinstance(v, float) and not math.isfinite(v):
                    hits.append({"file": rel, "what": "nan", "where": path, "value": str(v)})
                elif isinstance(v, (int, float)) and not isinstance(v, bool) and abs(v) > ABSURD:
                    hits.append({"file": rel, "what": "absurd", "where": path, "value": f"{v:.3g}"})
                elif isinstance(v, str) and BAD_WORD.fullmatch(v.strip()):
                    hits.append({"file": rel, "what": "nan", "where": path, "value": v})
            continue
        csv_like = p.suffix in (".csv", ".tsv")
        for rx, what, maybe in ((BAD_WORD, "nan", _maybe_bad), (BIG_EXP, "absurd", _maybe_big)):
            if not maybe(text):
                continue
            for m in rx.finditer(text):
                if csv_like:
                    lineno, col = _cell_column(text, m.start())
                    where = f"{col} (line {lineno})"
                else:
                    lineno = text.count("\n", 0, m.start()) + 1
                    a = max(0, m.start() - 40)
                    where = f"line {lineno}: ...{text[a : m.end() + 20]!r}"
                hits.append({"file": rel, "what": what, "where": where, "value": m.group(0)})
                break
    return hits


_RANK = ["summary.json", "timeseries.csv", "derived.csv", "fitted.toml", "runs.csv"]


def _file_rank(hit: dict) -> tuple:
    name = Path(hit["file"]).name
    suffix_rank = {".csv": 0, ".json": 1, ".toml": 2, ".md": 3, ".html": 4}
    return (
        _RANK.index(name) if name in _RANK else len(_RANK),
        suffix_rank.get(Path(name).suffix, 5),
        name,
    )


def _column_of(hit: dict) -> str:
    """Where a hit is, as much of it as names the finding: the CSV column; the JSON
    key's first part (``parameters`` echoes the accepted inputs); the file otherwise."""
    where = hit["where"]
    if hit["file"].endswith(".json"):
        head = where.split(".")[0].split("[")[0]
        return "parameters (the accepted input, echoed)" if head == "parameters" else head
    if hit["file"].endswith((".csv", ".tsv")):
        return where.split(" (line")[0]
    return "text"


# -- one case ---------------------------------------------------------------------------


def command_of(argv: list[str]) -> str:
    words = [a for a in argv[:2] if not a.startswith("-")]
    if words[:1] in (["params"], ["fmu"]):
        return " ".join(words[:2])
    return words[0] if words else "(none)"


def findings_of(case: Case, res: dict, folder: Path, strays: list[str]) -> list[dict]:  # noqa: C901 (one branch per kind of finding)
    cmd = command_of(case.argv)
    out: list[dict] = []

    def add(kind, key, detail):
        out.append({"kind": kind, "key": key, "detail": detail})

    if "exc" in res:
        e = res["exc"]
        add("traceback", f"{e['type']} at {e['where']}", f"{e['message']} [innermost {e['last']}]")
    if "Traceback (most recent call last)" in res["stderr"]:
        last = [ln for ln in res["stderr"].splitlines() if ln.strip()][-1][:120]
        add("traceback-text", f"Traceback printed by {cmd}: {last.split(':')[0]}", last)
    if "hang" in res:
        h = res["hang"]
        # a hang in Python is named by its frame; one in C (the worker had to be killed)
        # sits in the same few frames whatever the cause, so its mutation class names it
        key = f"{cmd} hangs at {h['where']}"
        if h["how"] != "alarm":
            key += f" (in C) [{case.kind or 'unclassified'}]"
        add(
            "hang",
            key,
            f"no result after {case.timeout:g} s of CPU ({h['how']}; innermost "
            f"{h.get('last', '')}; mutation class {case.kind})",
        )
    if "crash" in res:
        add("crash", f"{cmd} crashes with {res['crash']}", res["crash"])
    rc = res.get("rc")
    if rc == 2:
        lines = [ln for ln in res["stderr"].splitlines() if ln.strip()]
        bad = [ln for ln in lines if not ln.startswith("error:")]
        if not lines:
            add("exit2-format", f"{cmd}: exit 2 with nothing on stderr", "")
        elif bad:
            if bad[0].startswith("usage:"):
                key = "argparse refusals print a usage block, not error: lines"
            else:
                key = f"{cmd}: exit-2 message line not starting with 'error:'"
            add("exit2-format", key, bad[0][:160])
    if rc in (0, 3, 4):  # done, with a limit broken or some runs failed: outputs written
        # one finding per symptom and case, named by the most telling file
        hits = scan_outputs(folder / "out")
        for what in ("nan", "absurd", "unreadable"):
            mine = sorted((h for h in hits if h["what"] == what), key=_file_rank)
            if not mine:
                continue
            first = mine[0]
            others = sorted({Path(h["file"]).name for h in mine[1:]} - {Path(first["file"]).name})
            add(
                "absurd-output" if what == "absurd" else "nan-output",
                f"{cmd} writes {what} in {Path(first['file']).name}: {_column_of(first)}",
                f"{first['file']}: {first['where']} = {first.get('value', '')}"
                + (f" (also in {', '.join(others)})" if others else ""),
            )
        m = BAD_WORD.search(res["stdout"])
        if m:
            a = max(0, m.start() - 50)
            snippet = res["stdout"][a : m.end() + 10].replace("\n", " | ")
            add("nan-output", f"{cmd} prints {m.group(0).lower()} on stdout", snippet)
    for text in case.forbid:
        blob = res["stdout"] + res["stderr"]
        if text in blob:
            i = blob.index(text)
            add(
                "leak",
                f"{cmd} quotes file content ({text!r}) in a message",
                blob[max(0, i - 80) : i + 40],
            )
    if strays:
        # one finding per case: named by where the files went (relative to the case)
        tops = sorted({s.split("/")[0] if "/" in s else s for s in strays})
        shown = ", ".join(strays[:4]) + (f" and {len(strays) - 4} more" if len(strays) > 4 else "")
        add(
            "stray-write",
            f"{cmd} writes outside the output folder ({tops[0]}{', ...' if len(tops) > 1 else ''})",
            shown,
        )
    for w in res.get("warnings", []):
        out.append(
            {"kind": "python-warning", "key": f"{cmd}: {w.split(':')[0]}: {w[:90]}", "detail": w}
        )
    return out


class _Fake:
    """Stands for any matplotlib object in "fake" plot mode: every attribute is a
    method that accepts anything and returns another fake."""

    def __getattr__(self, name):
        if name.startswith("__"):
            raise AttributeError(name)
        return _Fake()

    def __call__(self, *args, **kwargs):
        return _Fake()

    def savefig(self, fname, *args, **kwargs):
        _write_stub(fname)

    # what the figure code unpacks or measures: an empty legend, unit limits, a window
    # extent of 100 by 100 pixels (the Sobol and Morris figures' name lanes divide by it)
    width = height = 100.0

    def get_legend_handles_labels(self):
        return [], []

    def get_xlim(self):
        return 0.0, 1.0

    get_ylim = get_xlim

    def __len__(self):
        return 0


def _write_stub(fname) -> None:
    data = b"\x89PNG\r\n\x1a\n(cstsim fuzz stub)"
    if hasattr(fname, "write"):
        fname.write(data)
    else:
        Path(fname).write_bytes(data)


def _fake_subplots(nrows=1, ncols=1, *, squeeze=True, **kwargs):
    import numpy as np

    axes = np.empty((nrows, ncols), dtype=object)
    for i in range(nrows):
        for j in range(ncols):
            axes[i, j] = _Fake()
    if squeeze:
        axes = axes[0, 0] if axes.size == 1 else axes.ravel() if 1 in (nrows, ncols) else axes
    return _Fake(), axes


def _stub_savefig():
    """Figure.savefig writing a stub file: drawing is most of a figure's cost; one
    case in PLOT_EVERY draws for real."""
    import matplotlib.figure

    real = matplotlib.figure.Figure.savefig

    def stub(self, fname, *args, **kwargs):
        _write_stub(fname)

    return real, stub


HOME_FILES = {"run", "faulthandler.txt"}


def run_case(case: Case, root: Path) -> dict:
    """Build the case's files below root/c<seed>, run it, check it, clean up."""
    folder = root / f"c{case.seed}"
    if folder.exists():
        _rmtree(folder)
    folder.mkdir(parents=True)
    for rel, data in case.files.items():
        p = folder / rel
        p.parent.mkdir(parents=True, exist_ok=True)
        p.write_bytes(data.replace(b"{d}", str(folder).encode()))
    for link, target in case.symlinks.items():
        p = folder / link
        p.parent.mkdir(parents=True, exist_ok=True)
        os.symlink(target.replace("{d}", str(folder)), p)
    for rel in case.readonly:
        (folder / rel).mkdir(parents=True, exist_ok=True)
        os.chmod(folder / rel, 0o555)
    argv = [a.replace("{d}", str(folder)) for a in case.argv]
    before = {p for p in folder.rglob("*")}
    old_cwd = os.getcwd()
    if case.cwd:
        (folder / case.cwd).mkdir(parents=True, exist_ok=True)
        os.chdir(folder / case.cwd)
    import matplotlib.figure
    import matplotlib.pyplot

    real, stub = _stub_savefig()
    real_subplots = matplotlib.pyplot.subplots
    matplotlib.figure.Figure.savefig = real if case.plot == "draw" else stub
    if case.plot == "fake":
        matplotlib.pyplot.subplots = _fake_subplots
    try:
        res = call_main(argv, case.timeout, drop_dac=bool(case.readonly))
    finally:
        matplotlib.figure.Figure.savefig = real
        matplotlib.pyplot.subplots = real_subplots
        os.chdir(old_cwd)
        try:
            import matplotlib.pyplot as plt

            plt.close("all")
        except Exception:  # noqa: BLE001
            pass
    home = root.parent
    strays = [root / p for p in os.listdir(root) if p != folder.name]
    strays += [home / p for p in os.listdir(home) if p not in HOME_FILES]
    escape = home / "escape"
    if escape.exists():
        strays += list(escape.iterdir())
    named = [str(p.relative_to(home)) for p in strays if p != escape]
    if case.cwd_writes:
        named = [n for n in named if not n.startswith("run/")]
    if case.outputs_in:
        allowed = folder / case.outputs_in
        for p in sorted(set(folder.rglob("*")) - before):
            if p.is_dir() and not p.is_symlink():
                continue
            if allowed not in p.parents:
                named.append(str(p.relative_to(folder)))
    res["inspect"] = {rel: _look(folder / rel) for rel in case.inspect}
    res["findings"] = findings_of(case, res, folder, named)
    for p in strays:
        _rmtree(p)
    _rmtree(folder)
    return res


def _look(p: Path) -> dict:
    """What is at ``p``: a link (and its target), a file (size, first bytes) or nothing."""
    if p.is_symlink():
        return {"type": "link", "target": os.readlink(p)}
    if p.is_file():
        with open(p, "rb") as fh:
            head = fh.read(200)
        return {"type": "file", "size": p.stat().st_size, "head": head.decode(errors="replace")}
    if p.is_dir():
        return {"type": "dir", "entries": sorted(os.listdir(p))}
    return {"type": "missing"}


def _rmtree(p: Path) -> None:
    def unlock(func, path, exc):
        try:
            os.chmod(os.path.dirname(path), 0o755)
            os.chmod(path, 0o755)
            func(path)
        except OSError:
            pass

    if p.is_symlink() or p.is_file():
        p.unlink()
    elif p.exists():
        for sub in [p, *p.rglob("*")]:
            if sub.is_dir() and not sub.is_symlink():
                try:
                    os.chmod(sub, 0o755)
                except OSError:
                    pass
        shutil.rmtree(p, onerror=unlock)


# -- the worker and its watchdog -----------------------------------------------------


def _send(fd: int, msg: dict) -> None:
    data = (json.dumps(msg, default=str) + "\n").encode()
    view = memoryview(data)
    while view:
        n = os.write(fd, view)
        view = view[n:]


def _limit_memory() -> None:
    try:
        with open("/proc/self/status") as fh:
            vm = next(int(ln.split()[1]) * 1024 for ln in fh if ln.startswith("VmSize:"))
        limit = vm + MEMORY_HEADROOM
        resource.setrlimit(resource.RLIMIT_AS, (limit, limit))
    except (OSError, ValueError, StopIteration):
        pass


def speed_up_argparse() -> None:
    """Building the command line's parser is half the cost of a refused case: its
    gettext look-ups and terminal-size queries are made cheap (messages stay the same,
    English; the help width is 80 columns)."""
    import argparse

    argparse._ = lambda text: text
    argparse.ngettext = lambda one, many, n: one if n == 1 else many
    os.environ["COLUMNS"], os.environ["LINES"] = "80", "25"
    os.environ["LANGUAGE"] = "C"
    from doors import cache_cli_parser

    cache_cli_parser()


def _worker(
    fd: int, make: Callable[[int], Case], seeds: list[int], root: Path, dump: Path, full: bool
):
    """The forked worker: never returns."""
    code = 0
    try:
        speed_up_argparse()
        os.environ["MPLBACKEND"] = "Agg"
        _limit_memory()
        root.mkdir(parents=True, exist_ok=True)
        for left in os.listdir(root):  # the folder of a case whose worker was killed
            _rmtree(root / left)
        os.chdir(root)
        dump_fh = open(dump, "w")
        # the parent asks for the Python frames with SIGUSR1 before it kills a worker
        # stuck in C (faulthandler answers from C, without the interpreter)
        faulthandler.register(signal.SIGUSR1, file=dump_fh, all_threads=True)
        for seed in seeds:
            t0 = time.perf_counter()
            try:
                case = make(seed)
            except Exception as exc:  # noqa: BLE001 - a harness bug, reported as such
                _send(fd, {"start": seed, "timeout": 60, "argv": [], "desc": "", "kind": ""})
                _send(
                    fd,
                    {
                        "done": seed,
                        "rc": None,
                        "elapsed": 0.0,
                        "findings": [
                            {
                                "kind": "harness",
                                "key": f"case generator: {exc_name(exc)}",
                                "detail": "".join(traceback.format_exception(exc))[-1500:],
                            }
                        ],
                    },
                )
                continue
            _send(
                fd,
                {
                    "start": seed,
                    "timeout": case.timeout,
                    "argv": case.argv,
                    "desc": case.desc,
                    "kind": case.kind,
                },
            )
            dump_fh.seek(0)
            dump_fh.truncate()
            res = run_case(case, root)
            res["gen_time"] = time.perf_counter() - t0 - res["elapsed"]
            _send(
                fd,
                {
                    "done": seed,
                    "rc": res.get("rc"),
                    "elapsed": res["elapsed"],
                    "findings": res["findings"],
                    "stderr": res["stderr"][-(100_000 if full else 600) :],
                    "stdout": res["stdout"][-(100_000 if full else 300) :],
                    "hang": res.get("hang"),
                    "inspect": res.get("inspect", {}),
                },
            )
    except BaseException:  # noqa: BLE001
        code = 3
        try:
            _send(fd, {"fatal": traceback.format_exc()[-2000:]})
        except OSError:
            pass
    finally:
        os._exit(code)


def _dumped_frame(dump: Path) -> tuple[str, str]:
    """Innermost cstsim frame of the main thread in a faulthandler dump."""
    try:
        text = dump.read_text(errors="replace")
    except OSError:
        return "(no dump)", ""
    blocks = re.split(r"\n(?=(?:Current thread|Thread) 0x)", text)
    with_frames = [b for b in blocks if 'File "' in b]
    # the worker's main thread runs the cases from _worker (other threads: tqdm, dask)
    main = next((b for b in with_frames if " in _worker" in b), None)
    main = main or (with_frames[0] if with_frames else "")
    frames = re.findall(r'File "([^"]+)", line (\d+) in (\S+)', main)
    own = next(
        (f"{short_path(f)}:{fn}" for f, _, fn in frames if is_product(f)), "(no cstsim frame)"
    )
    last = f"{short_path(frames[0][0])}:{frames[0][2]}" if frames else ""
    return own, last


@dataclass
class FamilyReport:
    family: str
    cases: int = 0
    wall: float = 0.0
    case_time: float = 0.0
    cpu: float = 0.0  # CPU seconds of the workers (what the family costs on a busy machine)
    rc: Counter = field(default_factory=Counter)
    findings: dict = field(default_factory=dict)  # key -> entry
    restarts: int = 0
    results: dict = field(default_factory=dict)  # seed -> outcome (run_family(full=True))

    def add(self, seed: int, meta: dict, found: list[dict]) -> None:
        for f in found:
            key = (f["kind"], f["key"])
            e = self.findings.setdefault(
                key,
                {
                    "kind": f["kind"],
                    "key": f["key"],
                    "detail": f["detail"],
                    "seeds": [],
                    "desc": meta.get("desc", ""),
                    "argv": meta.get("argv", []),
                    "count": 0,
                },
            )
            e["count"] += 1
            if len(e["seeds"]) < 8 and seed not in e["seeds"]:
                e["seeds"].append(seed)
            variants = e.setdefault("variants", [])
            if f["detail"] != e["detail"] and f["detail"] not in variants and len(variants) < 12:
                variants.append(f["detail"])

    def failing(self) -> list[dict]:
        return [e for e in self.findings.values() if e["kind"] in FAILING]

    def summary_line(self) -> str:
        rcs = ", ".join(f"{k}: {v}" for k, v in sorted(self.rc.items(), key=lambda kv: str(kv[0])))
        fail = self.failing()
        return (
            f"{self.family:8s} {self.cases:5d} cases {self.cpu:6.1f} s CPU {self.wall:6.1f} s wall "
            f"({1e3 * self.cpu / max(self.cases, 1):5.1f} ms CPU/case)  exit codes {{{rcs}}}  "
            f"{len(fail)} distinct failures "
            f"({sum(e['count'] for e in fail)} cases), {self.restarts} worker restarts"
        )

    def failure_text(self, limit: int = 60) -> str:
        lines = []
        for e in sorted(self.failing(), key=lambda e: (e["kind"], e["key"]))[:limit]:
            lines.append(
                f"[{e['kind']}] {e['key']}  x{e['count']}  seeds {e['seeds'][:4]}\n"
                f"      {e['desc'][:150]}\n      {e['detail'][:200]}"
            )
        more = len(self.failing()) - limit
        if more > 0:
            lines.append(f"... and {more} more")
        return "\n".join(lines)

    def to_json(self) -> dict:
        return {
            "family": self.family,
            "cases": self.cases,
            "wall": self.wall,
            "cpu": self.cpu,
            "case_time": self.case_time,
            "rc": {str(k): v for k, v in self.rc.items()},
            "findings": list(self.findings.values()),
        }


def run_family(  # noqa: C901 (the run's stages and its report, in order)
    family: str, make: Callable[[int], Case], seeds: list[int], work: Path, full: bool = False
) -> FamilyReport:
    """Run ``make(seed)`` for every seed in forked workers; see the module text."""
    report = FamilyReport(family)
    root = work / family / "run"
    dump = work / family / "faulthandler.txt"
    root.mkdir(parents=True, exist_ok=True)
    pending = list(seeds)
    done: set[int] = set()
    # mutation classes seen hanging: after two, a case of the same class is killed after
    # FAST_KILL s (it hangs the same way; only the time to say so changes)
    hung: Counter = Counter()
    hung_where: dict[str, tuple[str, str]] = {}
    t_start = time.perf_counter()
    cpu_start = children_cpu()
    sys.stdout.flush()
    sys.stderr.flush()
    while pending:
        r, w = os.pipe()
        # the worker must not copy the parent's heap page by page: the garbage collector
        # leaves the objects that exist now alone (gc.freeze) in both processes
        gc.collect()
        gc.freeze()
        pid = os.fork()
        if pid == 0:
            os.close(r)
            _worker(w, make, pending, root, dump, full)
        gc.unfreeze()
        os.close(w)
        report.restarts += 1
        current: dict | None = None
        buf = b""
        while True:
            ready, _, _ = select.select([r], [], [], 30.0 if current is None else 0.05)
            over = None
            if current is not None:
                used = _proc_cpu(pid) - current["cpu0"]
                if used > current["cpu_limit"]:
                    over = "killed, stuck in C"
                elif time.monotonic() - current["t0"] > current["wall_limit"]:
                    over = "killed, no progress (blocked, not computing)"
            if over:
                os.kill(pid, signal.SIGUSR1)  # faulthandler writes the Python frames
                time.sleep(0.1)
                os.kill(pid, signal.SIGKILL)
                os.waitpid(pid, 0)
                own, last = _dumped_frame(dump)
                kind = current["kind"]
                how = over
                if current.get("fast") and kind in hung_where:
                    own, last, how = hung_where[kind]
                hung[kind] += 1
                hung_where.setdefault(kind, (own, last, how))
                seed = current["start"]
                case = Case(family, seed, current["argv"], current["desc"], current["kind"])
                case.timeout = current["timeout"]
                res = {"hang": {"where": own, "last": last, "how": how}, "stdout": "", "stderr": ""}
                found = findings_of(case, res, Path("/nonexistent"), [])
                report.add(seed, current, found)
                report.results[seed] = {
                    "rc": None,
                    "findings": found,
                    "stdout": "",
                    "stderr": "",
                    "elapsed": current["timeout"],
                }
                report.rc["hang"] += 1
                report.cases += 1
                report.case_time += (
                    FAST_KILL if current.get("fast") else current["timeout"] + KILL_AFTER
                )
                done.add(seed)
                break
            if not ready:
                continue
            chunk = os.read(r, 1 << 16)
            if not chunk:
                _, status = os.waitpid(pid, 0)
                if current is not None:
                    seed = current["start"]
                    if os.WIFSIGNALED(status):
                        sig = signal.Signals(os.WTERMSIG(status)).name
                    else:
                        sig = f"exit status {os.WEXITSTATUS(status)}"
                    case = Case(family, seed, current["argv"], current["desc"], current["kind"])
                    res = {"crash": f"worker died: {sig}", "stdout": "", "stderr": ""}
                    found = findings_of(case, res, Path("/nonexistent"), [])
                    report.add(seed, current, found)
                    report.results[seed] = {
                        "rc": None,
                        "findings": found,
                        "stdout": "",
                        "stderr": "",
                        "elapsed": 0.0,
                    }
                    report.rc["crash"] += 1
                    report.cases += 1
                    done.add(seed)
                break
            buf += chunk
            *lines, buf = buf.split(b"\n")
            for line in lines:
                msg = json.loads(line)
                if "start" in msg:
                    current = msg
                    current["cpu_limit"] = msg["timeout"] + KILL_AFTER
                    if msg["kind"] and hung[msg["kind"]] >= 2:
                        current["fast"] = True
                        current["cpu_limit"] = min(current["cpu_limit"], FAST_KILL)
                    current["cpu0"] = _proc_cpu(pid)
                    current["t0"] = time.monotonic()
                    current["wall_limit"] = max(WALL_FACTOR * msg["timeout"], WALL_MIN)
                elif "done" in msg:
                    seed = msg["done"]
                    report.add(seed, current or {}, msg["findings"])
                    if full:
                        report.results[seed] = msg
                    rc = msg["rc"]
                    kinds = {f["kind"] for f in msg["findings"]}
                    if msg.get("hang") and current and current.get("kind"):
                        h = msg["hang"]
                        hung[current["kind"]] += 1
                        hung_where.setdefault(current["kind"], (h["where"], h["last"], h["how"]))
                    report.rc[
                        "traceback" if "traceback" in kinds else "hang" if "hang" in kinds else rc
                    ] += 1
                    report.cases += 1
                    report.case_time += msg["elapsed"]
                    done.add(seed)
                    current = None
                elif "fatal" in msg:
                    report.add(
                        -1,
                        {"desc": "worker"},
                        [{"kind": "harness", "key": "worker failed", "detail": msg["fatal"]}],
                    )
        os.close(r)
        pending = [s for s in pending if s not in done]
    report.wall = time.perf_counter() - t_start
    report.cpu = children_cpu() - cpu_start
    return report


def _proc_cpu(pid: int) -> float:
    """CPU seconds process ``pid`` has used (all its threads), from /proc."""
    try:
        with open(f"/proc/{pid}/stat") as fh:
            fields = fh.read().rsplit(")", 1)[1].split()
        return (int(fields[11]) + int(fields[12])) / _CLK_TCK
    except (OSError, IndexError, ValueError):
        return 0.0


_CLK_TCK = os.sysconf("SC_CLK_TCK")


def children_cpu() -> float:
    """CPU seconds of this process's finished children (and theirs)."""
    ru = resource.getrusage(resource.RUSAGE_CHILDREN)
    return ru.ru_utime + ru.ru_stime


# -- session registry -----------------------------------------------------------------

REPORTS: dict[str, FamilyReport] = {}
EXTRA_LINES: list[str] = []  # measurements of the regression tests (time, peak RSS)


def record(report: FamilyReport) -> None:
    REPORTS[report.family] = report


def run_one(case: Case, work: Path) -> dict:
    """One case in a forked worker (timeouts, crash and hang handling as in a family):
    its exit status, full stdout and stderr, and findings."""
    case.seed = 0
    rep = run_family(case.family, lambda seed: case, [0], work, full=True)
    out = rep.results[0]
    out["failing"] = [f for f in out["findings"] if f["kind"] in FAILING]
    return out


def describe(out: dict) -> str:
    """A failure message for a regression test: status, failures, stderr."""
    lines = [f"exit status {out.get('rc')}"]
    lines += [f"[{f['kind']}] {f['key']}: {f['detail'][:300]}" for f in out.get("findings", [])]
    if out.get("stderr"):
        lines.append("stderr:\n" + out["stderr"][-1500:])
    return "\n".join(lines)


def note(line: str) -> None:
    EXTRA_LINES.append(line)
    print(line)
