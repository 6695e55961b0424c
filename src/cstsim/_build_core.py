"""cffi build script for the cstsim C core (API mode, run by ``pip install``)."""

import os
import shlex
import subprocess
from pathlib import Path

from cffi import FFI

ROOT = Path(__file__).resolve().parents[2]
CORE = ROOT / "core"
SOURCES = sorted(str(p.relative_to(ROOT)) for p in (CORE / "src").glob("*.c"))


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
ffibuilder.cdef(declarations())
ffibuilder.set_source(
    "cstsim._core",
    '#include "cstsim.h"',
    sources=SOURCES,
    include_dirs=[str(CORE / "include")],
    extra_compile_args=["-std=c11", "-O2", "-Wall", "-Wextra"],
    libraries=["m"],
)

if __name__ == "__main__":
    ffibuilder.compile(verbose=True)
