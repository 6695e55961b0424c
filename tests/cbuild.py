"""Building and running C test programs: compiler, flags (from core/flags.mk), sanitizer
reports."""

import os
import re
import shutil
import subprocess
import warnings
from pathlib import Path

import pytest

from cstsim._cflags import flags

# the flags of core/flags.mk, the one place they are set
WARNINGS = flags("CST_STD", "CST_WARNINGS")
OPTIMIZE = flags("CST_OPTIMIZE")
SANITIZE = flags("CST_SANITIZE")
THREAD_SANITIZE = flags("CST_THREAD_SANITIZE")
LIBS = flags("CST_TEST_LIBS")
# what AddressSanitizer, LeakSanitizer, UBSan and ThreadSanitizer print on a finding
SANITIZER_REPORT = re.compile(
    r"ERROR: (Address|Leak)Sanitizer|runtime error:|WARNING: ThreadSanitizer|SUMMARY: \w+Sanitizer"
)
TIMEOUT = 300


def gcc() -> str:
    path = shutil.which("gcc")
    if path is None:
        pytest.fail(
            "gcc was not found on PATH; the tests of the C core need it (install gcc)",
            pytrace=False,
        )
    return path


def make() -> str:
    path = shutil.which("make")
    if path is None:
        pytest.fail(
            "make was not found on PATH; core/Makefile builds the C core (install make)",
            pytrace=False,
        )
    return path


def run(cmd, **kwargs) -> subprocess.CompletedProcess:
    return subprocess.run(cmd, capture_output=True, text=True, timeout=TIMEOUT, **kwargs)


def run_checks(exe: Path, env: dict[str, str] | None = None, min_checks: int = 50) -> str:
    """Run the test program; assert it passed every check and no sanitizer spoke up.

    ``min_checks``: fewer checks than the program has means it stopped early (the
    summary line is printed only at its end)."""
    proc = run([str(exe)], env={**os.environ, **(env or {})}, cwd=exe.parent)
    report = f"exit status {proc.returncode}\n--- stdout\n{proc.stdout}\n--- stderr\n{proc.stderr}"
    assert not SANITIZER_REPORT.search(proc.stderr), f"sanitizer report:\n{report}"
    assert proc.returncode == 0, report
    failed = [line for line in proc.stdout.splitlines() if line.startswith("not ok")]
    assert not failed, "\n".join(failed)
    summary = re.search(r"^# (\d+) checks, 0 failed$", proc.stdout, re.M)
    assert summary and int(summary.group(1)) >= min_checks, f"no final summary line:\n{report}"
    return proc.stdout


def probe_asan_options(work: Path) -> str:
    """ASAN_OPTIONS for the sanitizer run, with leak detection where it works.

    LeakSanitizer works where these tests were written (gcc 12 on Debian, in a
    container), so leaks are reported there.  It cannot run everywhere (under ptrace,
    or where the container forbids what it needs: "LeakSanitizer has encountered a
    fatal error"); a small program that leaks on purpose tells, and where no leak is
    reported the run falls back to detect_leaks=0 with a warning."""
    src = work / "leak.c"
    src.write_text(
        "#include <stdio.h>\n#include <stdlib.h>\n"
        "int main(void)\n{\n    char *p = malloc(64);\n    p[0] = 'x';\n"
        '    printf("%c\\n", p[0]);\n    p = NULL;\n    return p != NULL;\n}\n'
    )
    exe = work / "leak"
    proc = run([gcc(), "-g", "-fsanitize=address", str(src), "-o", str(exe)])
    assert proc.returncode == 0, f"cannot build with -fsanitize=address:\n{proc.stderr}"
    proc = run([str(exe)], env={**os.environ, "ASAN_OPTIONS": "detect_leaks=1"})
    if "LeakSanitizer: detected memory leaks" in proc.stderr:
        return "detect_leaks=1:halt_on_error=1"
    warnings.warn(
        "LeakSanitizer does not work here; the sanitizer run uses detect_leaks=0:\n"
        + proc.stderr.strip(),
        stacklevel=1,
    )
    return "detect_leaks=0:halt_on_error=1"


UBSAN_OPTIONS = "print_stacktrace=1:halt_on_error=1"
