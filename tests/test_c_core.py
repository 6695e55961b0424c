"""The C core on its own, built with gcc: warnings, sanitizers and an optimised build.

core/tests/test_core.c, with test_api.c and test_support.c, drives the core through its
public API (built-in scenarios and their energy, heat and kinematic balances,
reentrancy across interleaved models and threads, cst_clone_setup, enumerations,
derived quantities, batches, error paths).  Here it is compiled into pytest's temporary
directory, never into the source tree, and run; every check it prints must pass.  Every
flag comes from core/flags.mk; the optimised build is core/Makefile's own (the library,
then the tests linked with it).
"""

from pathlib import Path

from cbuild import (
    LIBS,
    SANITIZE,
    THREAD_SANITIZE,
    UBSAN_OPTIONS,
    WARNINGS,
    gcc,
    make,
    run,
    run_checks,
)

ROOT = Path(__file__).resolve().parents[1]
CORE = ROOT / "core"
CORE_SOURCES = sorted((CORE / "src").glob("*.c"))
TEST_SOURCES = [CORE / "tests" / f for f in ("test_core.c", "test_api.c", "test_support.c")]
INCLUDES = ["-I", str(CORE / "include"), "-I", str(CORE / "src")]


def build(out: Path, flags: list[str]) -> Path:
    """Compile the test program (test_core.c and its parts) with the core sources into the
    executable ``out``."""
    cmd = [gcc(), *WARNINGS, *flags, *INCLUDES, *map(str, TEST_SOURCES), *map(str, CORE_SOURCES)]
    proc = run([*cmd, *LIBS, "-o", str(out)], cwd=out.parent)
    assert proc.returncode == 0, f"build failed:\n{' '.join(cmd)}\n{proc.stderr}"
    assert proc.stderr.strip() == "", f"the build printed diagnostics:\n{proc.stderr}"
    return out


def test_core_under_address_and_undefined_sanitizers(tmp_path, asan_options):
    exe = build(tmp_path / "test_core_asan", SANITIZE)
    env = {"ASAN_OPTIONS": asan_options, "UBSAN_OPTIONS": UBSAN_OPTIONS}
    out = run_checks(exe, env)
    assert "ok - reentrancy:" in out and "ok - threads:" in out


def test_core_library_and_tests_from_the_makefile(tmp_path):
    """core/Makefile builds libcstsim.a with the strict flags and the tests against it."""
    proc = run([make(), "-C", str(CORE), f"BUILD={tmp_path}", "CC=gcc", f"{tmp_path}/test_core"])
    assert proc.returncode == 0, f"make failed:\n{proc.stdout}\n{proc.stderr}"
    assert all(f in proc.stdout for f in WARNINGS), f"the build did not use {WARNINGS}"
    assert (tmp_path / "libcstsim.a").is_file()
    assert not [line for line in proc.stderr.splitlines() if "warning" in line], proc.stderr
    run_checks(tmp_path / "test_core")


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
    exe = build(tmp_path / "test_core_tsan", THREAD_SANITIZE)
    run_checks(exe, {"TSAN_OPTIONS": "halt_on_error=1"})
