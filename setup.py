"""Build hook: compiles the C core into cstsim._core with cffi, and ships the C
sources inside the package (cstsim/core_src) so that an installed cstsim can
build FMUs."""

import shutil
from pathlib import Path

from setuptools import setup
from setuptools.command.build_py import build_py

CORE = Path(__file__).resolve().parent / "core"


class BuildWithCoreSources(build_py):
    def run(self):
        super().run()
        target = Path(self.build_lib) / "cstsim" / "core_src"
        for sub in ("src", "include", "fmi"):
            (target / sub).mkdir(parents=True, exist_ok=True)
            for f in sorted((CORE / sub).iterdir()):
                if f.is_file():
                    shutil.copy2(f, target / sub / f.name)


setup(
    cffi_modules=["src/cstsim/_build_core.py:ffibuilder"],
    cmdclass={"build_py": BuildWithCoreSources},
)
