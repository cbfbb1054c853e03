"""Test-session set-up: numba's cache keyed by quadenv's source code.

numba invalidates a cached kernel only when the file that defines it changes, not when a function
it inlines or calls from another file does (after an edit of ``quadenv/dynamics.py`` the env
kernel in ``quadenv/envs/kernel.py`` would still run the old physics from the cache, and the tests
would pass against code that no longer exists). The session therefore caches in a directory named
after a hash of the package's sources, unless ``NUMBA_CACHE_DIR`` is already set. numba reads the
variable when it is first imported, which quadenv does lazily, after this file runs.
"""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

from quadenv._aot import source_digest  # imports no numba

if "NUMBA_CACHE_DIR" not in os.environ:
    os.environ["NUMBA_CACHE_DIR"] = str(
        Path(tempfile.gettempdir()) / "quadenv-numba-cache" / f"{source_digest() % 2**64:016x}"
    )
