"""The one place that knows about numba: its JIT, its disk cache, and the env step compiled at
install (:mod:`quadenv._aot` builds it with numba's ``pycc`` from the same functions; this module
finds it at run time).

Every compiled function of quadenv is plain Python decorated with :func:`njit`. Setting the
environment variable ``QUADENV_DISABLE_JIT=1`` (or running without numba installed) leaves them as
plain Python, which is how the tests show that compiled and interpreted code agree.

numba caches each compiled function on disk and takes a cache entry as fresh while the file that
defines the function is unchanged. The env kernel (``quadenv/sim/kernel.py``) inlines functions
from other files (``dynamics.py``, ``rotors.py``, ``pcg64.py``), so an edit of those would leave
numba loading the kernel compiled from the old code. quadenv's functions are therefore cached with
a freshness stamp that also holds the digest of all of quadenv's Python sources
(:func:`source_digest`, the digest that also guards the install-built step): after an
edit anywhere in the package, every function compiles afresh once and is cached again. A function
compiled from code outside the package (the kernel of a task a user wrote,
:func:`quadenv.sim.kernel.assemble`) names those files (``sources=``), whose contents join the
stamp.

Where the cache lives: in ``NUMBA_CACHE_DIR`` where it is set; else, for a checkout (the folder
above the package holds quadenv's ``pyproject.toml``: an editable install, the tests), in
``__pycache__`` beside the sources, as numba does; for an installed quadenv, in the user's cache
directory (numba's, ``~/.cache/numba`` on Linux), never in the installed package: pip leaves
files it did not install behind when it uninstalls, and such a leftover ``quadenv/`` folder shadows
a later editable install as an empty namespace package; a read-only site-packages stays unwritten
as well. Where none of these is writable, the functions compile in every process, uncached.

The install also compiles the shipped tasks' vector steps for the machine it runs on and ships
numba's cache files of them in the package (``quadenv/_kernels``, :data:`SHIPPED_CACHE`, written
by ``setup.py`` through :mod:`quadenv._aot`): a quadenv function's entry is looked for there when
the writable cache has none, read only, and fresh while the source digest and the machine (numba's
key: CPU name and features) are the same, so that a fresh install's first vector step loads its
step instead of compiling it.
"""

from __future__ import annotations

import hashlib
import importlib
import os
import re
import warnings
from pathlib import Path

DISABLED = os.environ.get("QUADENV_DISABLE_JIT", "0") not in ("", "0")

try:  # pragma: no cover - exercised by the presence or absence of numba
    if DISABLED:
        raise ImportError
    import numba as _numba
    from numba.core import caching as _caching

    ENABLED = True
except ImportError:  # pragma: no cover
    _numba = None
    ENABLED = False

_digest: int | None = None  # quadenv's source digest, read once per process
_PACKAGE = os.path.dirname(os.path.realpath(__file__))
# numba's cache files of the steps the install compiled (read only); SHIP_CACHE_ENV names a folder
# to write them into instead of the usual cache (the install's build does)
SHIPPED_CACHE = os.path.join(_PACKAGE, "_kernels")
SHIP_CACHE_ENV = "QUADENV_SHIP_CACHE"


def is_checkout(package: str = _PACKAGE) -> bool:
    """Whether the package folder ``package`` is quadenv's source checkout (the folder above it
    holds quadenv's ``pyproject.toml``) rather than an installed copy."""
    try:
        with open(os.path.join(os.path.dirname(package), "pyproject.toml"), encoding="utf-8") as file:
            text = file.read()
    except (OSError, UnicodeDecodeError):
        return False
    return re.search(r'^name\s*=\s*"quadenv"\s*$', text, re.MULTILINE) is not None


CHECKOUT = is_checkout()


# the repository's baselines/ and train/, which the install puts inside the package (pyproject.toml)
# and a checkout keeps beside it: quadenv never imports them, and the digest is the same either way
_INSTALLED_BESIDE = ("baselines", "train")


def source_digest(package: str = _PACKAGE) -> int:
    """A digest (int64) of every Python source of the quadenv package: its paths and contents
    (without the ``quadenv.baselines`` and ``quadenv.train`` of an installed copy)."""
    root = Path(package)
    sha = hashlib.sha256()
    sources = [p for p in root.rglob("*.py") if p.relative_to(root).parts[0] not in _INSTALLED_BESIDE]
    for path in sorted(sources):
        sha.update(path.relative_to(root).as_posix().encode())
        sha.update(b"\0")
        sha.update(path.read_bytes())
        sha.update(b"\0")
    return int.from_bytes(sha.digest()[:8], "little", signed=True)


def _sources_digest() -> int:
    global _digest
    if _digest is None:
        _digest = source_digest()
    return _digest


def _stamped(locator: type) -> type:
    """numba's cache locator ``locator``, its freshness stamp extended by quadenv's source digest
    (a cache entry written from other sources of the package reads as stale)."""

    def get_source_stamp(self):
        return locator.get_source_stamp(self), _sources_digest()

    return type(f"Quadenv{locator.__name__}", (locator,), {"get_source_stamp": get_source_stamp})


def in_installed_package(py_file: str) -> bool:
    """Whether ``py_file`` is a source of an installed quadenv (not of a checkout)."""
    return not CHECKOUT and os.path.realpath(py_file).startswith(_PACKAGE + os.sep)


def _outside_installed_package(locator: type) -> type:
    """numba's ``__pycache__``-beside-the-source locator ``locator``, declining the sources of an
    installed quadenv, which the next locator (the user's cache directory) takes."""

    @classmethod
    def from_function(cls, py_func, py_file):
        if in_installed_package(py_file):
            return None
        return super(subclass, cls).from_function(py_func, py_file)

    subclass = type(locator.__name__, (locator,), {"from_function": from_function})
    return subclass


def _locators(classes) -> tuple[type, ...]:
    """numba's locators ``classes`` in numba's order (``NUMBA_CACHE_DIR``, ``__pycache__`` beside
    the source, the user's cache directory, IPython's, a zip archive's), each stamped with the
    source digest, the ``__pycache__`` one declining an installed quadenv's files (numba <= 0.59
    names them with a leading underscore)."""
    return tuple(
        _stamped(_outside_installed_package(c) if c.__name__.lstrip("_") == "InTreeCacheLocator" else c)
        for c in classes
    )


def files_digest(paths) -> str:
    """A digest of the contents of the files ``paths``."""
    import hashlib

    sha = hashlib.sha256()
    for path in paths:
        with open(path, "rb") as file:
            sha.update(file.read())
        sha.update(b"\0")
    return sha.hexdigest()[:16]


if ENABLED:  # pragma: no cover - with numba

    class _Implementation(_caching.FunctionCache._impl_class):
        _locator_classes = _locators(_caching.FunctionCache._impl_class._locator_classes)

    class SourcesCache(_caching.FunctionCache):
        """numba's per-function disk cache, fresh only for the same sources of all of quadenv;
        for quadenv's own functions, read from the install's shipped cache where the writable
        one has no entry (module docstring)."""

        _impl_class = _Implementation

        def __init__(self, py_func, sources=()):
            super().__init__(py_func)
            if sources:  # their contents join the stamp: an edit of them reads as stale
                stamp = (self._cache_file._source_stamp, files_digest(sources))
                self._cache_file._source_stamp = stamp
            # the shipped cache's entries: stamped by the sources' digest alone (the install's
            # copies of the files have other times than the build's)
            base, stamp = self._impl.filename_base, ("shipped", _sources_digest())
            self._shipped = None
            target = os.environ.get(SHIP_CACHE_ENV)
            if target and not sources:  # the install's build: compile into the package
                self._cache_file = _caching.IndexDataCacheFile(target, base, stamp)
            elif not sources and os.path.isdir(SHIPPED_CACHE):
                self._shipped = _caching.IndexDataCacheFile(SHIPPED_CACHE, base, stamp)

        def _load_overload(self, sig, target_context):
            data = super()._load_overload(sig, target_context)
            if data is None and self._shipped is not None and self._enabled:
                key = self._index_key(sig, target_context.codegen())
                data = self._shipped.load(key)
                if data is not None:
                    data = self._impl.rebuild(target_context, data)
            return data

        def has_entries(self) -> bool:
            """Whether the cache (or the shipped one) holds an entry of the function, fresh."""
            files = [self._cache_file] + ([self._shipped] if self._shipped is not None else [])
            return any(file._load_index() for file in files)


def njit(function=None, **options):
    """``numba.njit`` with quadenv's settings (cached per source digest, no fast-math), or,
    without numba, the function itself, marked as decorated (``__quadenv_njit__``: what
    :mod:`quadenv.tasks.checks` tells a compiled task function by, interpreted as well).

    fast-math stays off: it would let the compiler reorder floating-point sums, and compiled and
    interpreted results must agree to rounding. The per-env building blocks are marked
    ``inline="always"``: inlined into the batch loops, numba drops the reference counting of the
    array views they take, which otherwise costs more than the physics (docs/performance.md).
    """
    if not ENABLED:
        return _marked(function) if function is not None else _marked
    # ``sources``: files outside quadenv whose edits must recompile the function (module docstring)
    options = {"error_model": "numpy", **options}
    cache = options.pop("cache", True)
    sources = tuple(options.pop("sources", ()))

    def decorate(f):
        dispatcher = _numba.njit(**options)(f)
        if cache:  # what numba's cache=True does (Dispatcher.enable_caching), keyed on the sources
            try:
                dispatcher._cache = SourcesCache(f, sources)
            except RuntimeError as error:  # no locator could write: compile uncached
                _warn_uncached(error)
        return dispatcher

    return decorate(function) if function is not None else decorate


def _marked(function):
    function.__quadenv_njit__ = True
    return function


_warned_uncached = False


def _warn_uncached(error: RuntimeError) -> None:
    global _warned_uncached
    if not _warned_uncached:
        _warned_uncached = True
        warnings.warn(
            f"quadenv: numba's cache is off in this process ({error}); set NUMBA_CACHE_DIR to a"
            " writable folder, or make the user's cache directory writable, to compile the kernels"
            " once instead of in every process",
            RuntimeWarning,
            stacklevel=3,
        )


def prange(*args):
    """``numba.prange`` in compiled code (a parallel loop under ``parallel=True``); ``range`` when
    interpreted."""
    return range(*args)


if ENABLED:  # pragma: no cover - with numba
    prange = _numba.prange


# ------------------------------------------------------------------------------------------------
# The env step compiled at install (quadenv._aot builds it into the extension module AOT_MODULE)

AOT_MODULE = "quadenv._step_aot"
_aot_loaded: tuple[object | None, str] | None = None  # (module or None, status), on first use


def _load_aot() -> tuple[object | None, str]:
    if not ENABLED:
        return None, "off: interpreted (QUADENV_DISABLE_JIT or no numba)"
    if os.environ.get("QUADENV_DISABLE_AOT", "0") not in ("", "0"):
        return None, "off: QUADENV_DISABLE_AOT"
    try:
        module = importlib.import_module(AOT_MODULE)
    except ImportError:
        return None, "not built (the JIT steps every batch)"
    if module.source_digest() != _sources_digest():
        return None, "stale: the sources changed since it was built (the JIT steps every batch)"
    return module, "in use for batches of one env"


def aot_function(name: str):
    """A function of the install-built extension module (``step_blocks_<Task>``, a shipped
    task's step; ``reference_batch``, the Track task's reference table), or None where the module
    is off (``QUADENV_DISABLE_AOT``, interpreted), not built or stale."""
    global _aot_loaded
    if _aot_loaded is None:
        _aot_loaded = _load_aot()
    module = _aot_loaded[0]
    return getattr(module, name, None) if module is not None else None


def aot_status() -> str:
    """What :func:`aot_function` found, in words (printed by the benchmarks)."""
    aot_function("")
    return _aot_loaded[1]
