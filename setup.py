"""Builds the ahead-of-time compiled env step, ``quadenv._step_aot`` (see quadenv/_aot.py);
everything else about the package is in pyproject.toml.

Where it cannot be built (no C compiler, a numba without ``numba.pycc``), the install goes on
without it and the envs compile their kernel with numba's JIT at first use instead.
"""

import os
import sys

from setuptools import Extension, setup
from setuptools.command.build_ext import build_ext


class BuildAOT(build_ext):
    """build_ext for the one extension module, which numba.pycc compiles from quadenv's source."""

    def run(self):
        sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
        # the JIT cache the build fills stays out of the source tree
        os.environ.setdefault("NUMBA_CACHE_DIR", os.path.join(os.path.abspath(self.build_temp), "numba"))
        super().run()

    def build_extension(self, ext):
        path = self.get_ext_fullpath(ext.name)
        os.makedirs(os.path.dirname(path), exist_ok=True)
        try:
            from quadenv import _aot

            _aot.build(path)
        except Exception as exc:  # the JIT does the same work at first use
            print(f"quadenv: {ext.name} not built ({type(exc).__name__}: {exc}); the envs compile"
                  " their kernel with numba's JIT at first use", file=sys.stderr)  # fmt: skip
            self.extensions = [e for e in self.extensions if e is not ext]


setup(
    ext_modules=[Extension("quadenv._step_aot", sources=[])],
    cmdclass={"build_ext": BuildAOT},
)
