"""The fuzz families: seeded cases through the command line, counted per family.

Each test runs its family (fixed seeds in CI, more with --fuzz-long, one case with
--fuzz-seed N) and fails listing every distinct failure it met, with seeds that
reproduce it. FINDINGS.md catalogues them.
"""

import harness
import pytest


def run(family_module, fuzz_seeds, fuzz_work):
    seeds = fuzz_seeds(family_module.COUNT)
    report = harness.run_family(family_module.FAMILY, family_module.make, seeds, fuzz_work)
    harness.record(report)
    print("\n" + report.summary_line())
    failing = report.failing()
    if failing:
        pytest.fail(
            f"{len(failing)} distinct failures in {report.cases} {report.family} cases "
            f"(rerun one: -k {report.family} --fuzz-seed N):\n" + report.failure_text(),
            pytrace=False,
        )
    return report


def test_fuzz_params(fuzz_seeds, fuzz_work):
    import fam_params

    run(fam_params, fuzz_seeds, fuzz_work)


def test_fuzz_logs(fuzz_seeds, fuzz_work):
    import fam_logs

    run(fam_logs, fuzz_seeds, fuzz_work)


def test_fuzz_studies(fuzz_seeds, fuzz_work):
    import fam_studies

    run(fam_studies, fuzz_seeds, fuzz_work)


def test_fuzz_options(fuzz_seeds, fuzz_work):
    import fam_options

    run(fam_options, fuzz_seeds, fuzz_work)


def test_fuzz_fmu(fuzz_seeds, fmu_target, request):
    import time

    import fam_fmu

    fmu, exe = fmu_target
    seeds = fuzz_seeds(fam_fmu.COUNT)
    report = harness.FamilyReport(fam_fmu.FAMILY)
    t0 = time.perf_counter()
    cpu0 = harness.children_cpu()
    if request.config.getoption("--fuzz-seed"):
        for seed in seeds:  # one sequence, with its calls printed
            proc = fam_fmu.drive(exe, fmu, seed, 1, trace=True, batch=1)
            print(f"\nFMU sequence {seed}:\n{proc.stderr}")
            fam_fmu.parse(report, proc.stdout)
    else:
        first, end = seeds[0], seeds[-1] + 1
        for start in range(first, end, fam_fmu.CHUNK):
            proc = fam_fmu.drive(exe, fmu, start, min(fam_fmu.CHUNK, end - start))
            assert proc.returncode == 0, f"the driver failed:\n{proc.stderr[-2000:]}"
            fam_fmu.parse(report, proc.stdout)
    report.wall = report.case_time = time.perf_counter() - t0
    report.cpu = harness.children_cpu() - cpu0
    harness.record(report)
    print("\n" + report.summary_line())
    failing = report.failing()
    if failing:
        pytest.fail(
            f"{len(failing)} distinct failures in {report.cases} FMU call sequences "
            f"(rerun one with its calls printed: -k fmu --fuzz-seed N -s):\n"
            + report.failure_text(),
            pytrace=False,
        )
