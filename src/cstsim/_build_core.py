"""cffi build script for the cstsim C core (API mode, run by ``pip install``).

The binding module ``cstsim._core`` is cffi's generated wrapper linked with the
core's own sources.  The two are compiled apart, both with the flags of
``core/flags.mk``: the core's sources strictly (ISO C11, every warning an error),
by setup.py's build_ext, which links their objects into the module; the wrapper,
which includes Python.h and is not ISO C, with CST_WRAPPER_WARNINGS.
"""

import importlib.util
import os
import shlex
import subprocess
from pathlib import Path

from cffi import FFI

ROOT = Path(__file__).resolve().parents[2]
CORE = ROOT / "core"
# the core's sources and headers: setup.py compiles the sources; as dependencies
# of the module they (and the build's own files) make a change rebuild it
SOURCES = sorted(str(p.relative_to(ROOT)) for p in (CORE / "src").glob("*.c"))
HEADERS = sorted(
    str(p.relative_to(ROOT))
    for p in [*(CORE / "src").glob("*.h"), *(CORE / "include").glob("*"), CORE / "flags.mk"]
)
BUILD_FILES = ["setup.py", "src/cstsim/_build_core.py", "src/cstsim/_cflags.py"]


def _load_cflags():
    """cstsim._cflags, loaded by its path (cstsim is not importable while it is built)."""
    spec = importlib.util.spec_from_file_location(
        "cstsim_build_cflags", Path(__file__).resolve().parent / "_cflags.py"
    )
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


cflags = _load_cflags()


def declarations() -> str:
    """The public header, preprocessed: its declarations are the binding's cdef, so the
    two cannot drift apart."""
    cc = shlex.split(os.environ.get("CC", "cc"))  # CC may carry flags, as it often does
    proc = subprocess.run(
        [
            *cc,
            "-E",
            "-P",
            "-DCST_DECLARATIONS_ONLY",
            "-I",
            str(CORE / "include"),
            str(CORE / "include" / "cstsim.h"),
        ],
        capture_output=True,
        text=True,
        check=False,
    )
    if proc.returncode != 0:
        raise RuntimeError(f"cannot preprocess cstsim.h with {' '.join(cc)}:\n{proc.stderr}")
    return proc.stdout


ffibuilder = FFI()
# Ctrl-C while the core runs: the binding's own SIGINT handler asks the core to stop
# (cst_request_stop) and then calls the handler it replaced, Python's, which raises
# KeyboardInterrupt once the call returns.  Installed by cstsim.core.stop_on_interrupt.
STOP_ON_SIGNAL = r"""
#include <signal.h>
#include <string.h>
/* the handler each signal had before, by signal number */
#define CSTPY_SIGNALS 65
static struct sigaction cstpy_previous[CSTPY_SIGNALS];
static void cstpy_on_signal(int sig)
{
    cst_request_stop();
    const struct sigaction *prev = &cstpy_previous[sig];
    if (prev->sa_flags & SA_SIGINFO) {
        if (prev->sa_sigaction)
            prev->sa_sigaction(sig, NULL, NULL);
    } else if (prev->sa_handler != SIG_DFL && prev->sa_handler != SIG_IGN) {
        prev->sa_handler(sig);
    }
}
static int cstpy_stop_on_signal(int sig)
{
    struct sigaction now, act;
    if (sig <= 0 || sig >= CSTPY_SIGNALS || sigaction(sig, NULL, &now) != 0)
        return -1;
    if (!(now.sa_flags & SA_SIGINFO) && now.sa_handler == cstpy_on_signal)
        return 0; /* installed already */
    memset(&act, 0, sizeof act);
    act.sa_handler = cstpy_on_signal;
    act.sa_flags = now.sa_flags & SA_ONSTACK;
    sigemptyset(&act.sa_mask);
    cstpy_previous[sig] = now;
    return sigaction(sig, &act, NULL);
}
"""

ffibuilder.cdef(declarations())
ffibuilder.cdef("int cstpy_stop_on_signal(int sig);")
ffibuilder.set_source(
    "cstsim._core",
    '#include "cstsim.h"\n' + STOP_ON_SIGNAL,
    include_dirs=[str(CORE / "include")],
    extra_compile_args=cflags.flags("CST_STD", "CST_WRAPPER_WARNINGS", "CST_OPTIMIZE"),
    libraries=["m"],
    depends=[*SOURCES, *HEADERS, *BUILD_FILES],
)
