"""Builds what the install compiles ahead of time (see quadenv/_aot.py): the env step of a single
env, ``quadenv._step_aot``, and numba's cache files of the vector envs' steps for this machine,
``quadenv/_kernels``; everything else about the package is in pyproject.toml.

Where they cannot be built (no C compiler, a numba without ``numba.pycc``), the install goes on
without them and the envs compile their step with numba's JIT at first use instead. An editable
install (``pip install -e .``) builds the extension module only: a checkout's sources change, and
its JIT cache lies beside them (``quadenv/_jit.py``).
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
                  " their step with numba's JIT at first use", file=sys.stderr)  # fmt: skip
            self.extensions = [e for e in self.extensions if e is not ext]
        if self.inplace:  # an editable install: the checkout's own cache serves it
            return
        kernels = os.path.join(os.path.dirname(path), "_kernels")
        try:
            _aot.build_cache(kernels, os.path.dirname(os.path.abspath(__file__)))
        except Exception as exc:  # the JIT compiles them at first use
            print(f"quadenv: the vector envs' steps not compiled at install ({exc}); they compile"
                  " with numba's JIT at first use", file=sys.stderr)  # fmt: skip


setup(
    ext_modules=[Extension("quadenv._step_aot", sources=[])],
    cmdclass={"build_ext": BuildAOT},
)
