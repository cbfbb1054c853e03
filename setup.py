"""Builds what the install compiles ahead of time (see quadenv/_aot.py): the env step of a single
env, ``quadenv._step_aot``, and numba's cache files of the vector envs' steps for this machine,
``quadenv/_kernels``; everything else about the package is in pyproject.toml.

Where they cannot be built (no C compiler, a numba without ``numba.pycc``), the install goes on
without them and the envs compile their step with numba's JIT at first use instead. An editable
install (``pip install -e .``) builds the extension module only: a checkout's sources change, and
its JIT cache lies beside them (``quadenv/_jit.py``). A build of sources this machine has built
before copies the files from its build cache instead (``quadenv._aot.BuildCache``).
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
        # an editable install (pip install -e: setuptools' editable_mode, or build_ext --inplace):
        # the checkout's own cache serves the vector steps
        editable = self.inplace or getattr(self, "editable_mode", False)
        kernels = None if editable else os.path.join(os.path.dirname(path), "_kernels")
        try:
            from quadenv import _aot
        except Exception as exc:  # no numba: the envs run interpreted
            print(f"quadenv: {ext.name} not built ({type(exc).__name__}: {exc})", file=sys.stderr)
            self.extensions = [e for e in self.extensions if e is not ext]
            return
        try:
            cache = _aot.BuildCache.for_build(__file__)
        except Exception:  # a build like any other
            cache = None
        built = restored = False
        if cache is not None and cache.restore_module(path):
            restored = True
        else:
            try:
                _aot.build(path)
                built = True
            except Exception as exc:  # the JIT does the same work at first use
                print(f"quadenv: {ext.name} not built ({type(exc).__name__}: {exc}); the envs"
                      " compile their step with numba's JIT at first use", file=sys.stderr)  # fmt: skip
                self.extensions = [e for e in self.extensions if e is not ext]
                cache = None  # nothing to keep
        if kernels is not None:
            if cache is not None and cache.restore_kernels(kernels):
                restored = True
            else:
                try:
                    _aot.build_cache(kernels, os.path.dirname(os.path.abspath(__file__)))
                    built = True
                except Exception as exc:  # the JIT compiles them at first use
                    print(f"quadenv: the vector envs' steps not compiled at install ({exc}); they"
                          " compile with numba's JIT at first use", file=sys.stderr)  # fmt: skip
                    kernels = None
        if restored:
            print(f"quadenv: compiled files copied from the build cache {cache.entry}", file=sys.stderr)
        if built and cache is not None:
            cache.save(path, kernels)


setup(
    ext_modules=[Extension("quadenv._step_aot", sources=[])],
    cmdclass={"build_ext": BuildAOT},
)
