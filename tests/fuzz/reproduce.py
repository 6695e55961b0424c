"""Write one fuzz case's files to a folder and print its command line.

    .venv/bin/python tests/fuzz/reproduce.py FAMILY SEED [FOLDER]

FAMILY is params, logs, studies or options (for fmu: ``pytest tests/fuzz -k fmu
--fuzz-seed N -s`` prints the sequence's calls). The case is rebuilt from its seed
exactly as the fuzz test builds it; FOLDER (default ./fuzz-case-FAMILY-SEED) gets its
input files, and the printed command runs it by hand (add --debug for the traceback).
"""

from __future__ import annotations

import importlib
import shlex
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))


def main(argv: list[str]) -> int:
    if len(argv) < 2 or argv[0] not in ("params", "logs", "studies", "options"):
        print(__doc__)
        return 2
    family, seed = argv[0], int(argv[1])
    folder = Path(argv[2] if len(argv) > 2 else f"fuzz-case-{family}-{seed}").resolve()
    module = importlib.import_module(f"fam_{family}")
    case = module.make(seed)
    folder.mkdir(parents=True, exist_ok=True)
    for rel, data in case.files.items():
        p = folder / rel
        p.parent.mkdir(parents=True, exist_ok=True)
        p.write_bytes(data.replace(b"{d}", str(folder).encode()))
    for link, target in case.symlinks.items():
        (folder / link).parent.mkdir(parents=True, exist_ok=True)
        (folder / link).symlink_to(target.replace("{d}", str(folder)))
    for rel in case.readonly:
        (folder / rel).mkdir(parents=True, exist_ok=True)
        (folder / rel).chmod(0o555)
    args = [a.replace("{d}", str(folder)) for a in case.argv]
    print(f"# {family} case {seed}: {case.desc}")
    if case.readonly:
        print("# (the read-only folders are read-only for root only without CAP_DAC_OVERRIDE)")
    print("cstsim " + " ".join(shlex.quote(a) for a in args))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
