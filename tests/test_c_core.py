"""The C core on its own, built with gcc: warnings, sanitizers and an optimised build.

core/tests/test_core.c drives the core through its public API (built-in scenarios and
their energy, heat and kinematic balances, reentrancy across interleaved models and
threads, cst_clone_setup, error paths).  Here it is compiled into pytest's temporary
directory, never into the source tree, and run; every check it prints must pass.
"""

import os
import re
import shutil
import subprocess
import warnings
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
CORE = ROOT / "core"
CORE_SOURCES = sorted((CORE / "src").glob("*.c"))
TEST_SOURCE = CORE / "tests" / "test_core.c"
INCLUDES = ["-I", str(CORE / "include"), "-I", str(CORE / "src")]
WARNINGS = ["-std=c11", "-Wall", "-Wextra", "-Wpedantic", "-Werror"]
SANITIZE = [
    "-O1",
    "-g",
    "-fsanitize=address,undefined",
    "-fno-sanitize-recover=all",
    "-fno-omit-frame-pointer",
    "-pthread",
]
LIBS = ["-lm", "-pthread"]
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


def run(cmd, **kwargs) -> subprocess.CompletedProcess:
    return subprocess.run(cmd, capture_output=True, text=True, timeout=TIMEOUT, **kwargs)


def build(out: Path, flags: list[str]) -> Path:
    """Compile test_core.c with the core sources into the executable ``out``."""
    cmd = [gcc(), *WARNINGS, *flags, *INCLUDES, str(TEST_SOURCE), *map(str, CORE_SOURCES)]
    proc = run([*cmd, *LIBS, "-o", str(out)], cwd=out.parent)
    assert proc.returncode == 0, f"build failed:\n{' '.join(cmd)}\n{proc.stderr}"
    assert proc.stderr.strip() == "", f"the build printed diagnostics:\n{proc.stderr}"
    return out


def run_checks(exe: Path, env: dict[str, str] | None = None) -> str:
    """Run the test program; assert it passed every check and no sanitizer spoke up."""
    proc = run([str(exe)], env={**os.environ, **(env or {})}, cwd=exe.parent)
    report = f"exit status {proc.returncode}\n--- stdout\n{proc.stdout}\n--- stderr\n{proc.stderr}"
    assert not SANITIZER_REPORT.search(proc.stderr), f"sanitizer report:\n{report}"
    assert proc.returncode == 0, report
    failed = [line for line in proc.stdout.splitlines() if line.startswith("not ok")]
    assert not failed, "\n".join(failed)
    summary = re.search(r"^# (\d+) checks, 0 failed$", proc.stdout, re.M)
    assert summary and int(summary.group(1)) > 50, f"no final summary line:\n{report}"
    return proc.stdout


@pytest.fixture(scope="module")
def asan_options(tmp_path_factory) -> str:
    """ASAN_OPTIONS for the sanitizer run, with leak detection where it works.

    LeakSanitizer works where these tests were written (gcc 12 on Debian, in a
    container), so leaks are reported there.  It cannot run everywhere (under ptrace,
    or where the container forbids what it needs: "LeakSanitizer has encountered a
    fatal error"); a small program that leaks on purpose tells, and where no leak is
    reported the run falls back to detect_leaks=0 with a warning."""
    work = tmp_path_factory.mktemp("lsan-probe")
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


def test_core_sources_compile_without_warnings(tmp_path):
    assert CORE_SOURCES, "no C sources under core/src"
    for src in CORE_SOURCES:
        obj = tmp_path / (src.stem + ".o")
        cmd = [gcc(), *WARNINGS, *INCLUDES, "-c", str(src), "-o", str(obj)]
        proc = run(cmd)
        assert proc.returncode == 0, f"{src.name} does not compile:\n{proc.stderr}"
        assert proc.stderr.strip() == "", f"{src.name} gives warnings:\n{proc.stderr}"


def test_core_under_address_and_undefined_sanitizers(tmp_path, asan_options):
    exe = build(tmp_path / "test_core_asan", SANITIZE)
    env = {"ASAN_OPTIONS": asan_options, "UBSAN_OPTIONS": "print_stacktrace=1:halt_on_error=1"}
    out = run_checks(exe, env)
    assert "ok - reentrancy:" in out and "ok - threads:" in out


def test_core_optimised(tmp_path):
    exe = build(tmp_path / "test_core_o2", ["-O2"])
    run_checks(exe)


def test_core_threads_under_thread_sanitizer(tmp_path):
    """The threaded checks again under ThreadSanitizer: no data race between models."""
    probe = tmp_path / "probe.c"
    probe.write_text("int main(void)\n{\n    return 0;\n}\n")
    proc = run([gcc(), "-fsanitize=thread", str(probe), "-o", str(tmp_path / "probe")])
    # the project's machines have gcc's libtsan; a machine without it fails here
    # rather than passing without the check
    assert proc.returncode == 0 and run([str(tmp_path / "probe")]).returncode == 0, (
        f"ThreadSanitizer is not usable with this gcc:\n{proc.stderr}"
    )
    exe = build(tmp_path / "test_core_tsan", ["-O1", "-g", "-fsanitize=thread", "-pthread"])
    run_checks(exe, {"TSAN_OPTIONS": "halt_on_error=1"})
