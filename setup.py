"""Build hook: compiles the C core into cstsim._core with cffi."""

from setuptools import setup

setup(cffi_modules=["src/cstsim/_build_core.py:ffibuilder"])
