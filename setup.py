"""Build hooks: compile the C core into cstsim._core with cffi, and ship the C
sources inside the package (cstsim/core_src) so that an installed cstsim can
build FMUs.

The core's own sources are compiled here, apart from cffi's generated wrapper,
with the strict flags of core/flags.mk (ISO C11, every warning an error), and
their objects are linked into the module; the wrapper is compiled by the
ordinary build with the flags src/cstsim/_build_core.py gives it."""

import importlib.util
import shutil
from pathlib import Path

from setuptools import setup
from setuptools.command.build_ext import build_ext
from setuptools.command.build_py import build_py

ROOT = Path(__file__).resolve().parent
CORE = ROOT / "core"
# what an installed cstsim needs of the C core to build an FMU
SHIPPED = ("src", "include", "fmi", "fmi/include")
SHIPPED_FILES = ("flags.mk",)


def _cflags():
    """cstsim._cflags by its path: cstsim is not importable while it is built."""
    spec = importlib.util.spec_from_file_location(
        "cstsim_setup_cflags", ROOT / "src" / "cstsim" / "_cflags.py"
    )
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


class BuildWithCoreSources(build_py):
    def run(self):
        super().run()
        target = Path(self.build_lib) / "cstsim" / "core_src"
        for sub in SHIPPED:
            (target / sub).mkdir(parents=True, exist_ok=True)
            for f in sorted((CORE / sub).iterdir()):
                if f.is_file():
                    shutil.copy2(f, target / sub / f.name)
        for name in SHIPPED_FILES:
            shutil.copy2(CORE / name, target / name)


class BuildCoreStrictly(build_ext):
    """The core's sources compiled with CST_STD, CST_WARNINGS, CST_OPTIMIZE and
    CST_VISIBILITY into objects of their own, linked into cstsim._core beside cffi's
    wrapper (which calls the hidden core inside the module)."""

    def build_extension(self, ext):
        if ext.name == "cstsim._core":
            flags = _cflags().flags("CST_STD", "CST_WARNINGS", "CST_OPTIMIZE", "CST_VISIBILITY")
            sources = sorted(str(p) for p in (CORE / "src").glob("*.c"))
            objects = self.compiler.compile(
                sources,
                output_dir=self.build_temp,
                include_dirs=[str(CORE / "include"), str(CORE / "src")],
                extra_postargs=flags,
            )
            ext.extra_objects = [*objects, *(o for o in ext.extra_objects if o not in objects)]
        super().build_extension(ext)


setup(
    cffi_modules=["src/cstsim/_build_core.py:ffibuilder"],
    cmdclass={"build_py": BuildWithCoreSources, "build_ext": BuildCoreStrictly},
)
