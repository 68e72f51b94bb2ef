# Copyright 2026 The yaw_predictor authors
# SPDX-License-Identifier: Apache-2.0
"""
Compiling the engines: numba's njit with the project's options, and the first-run note.

Engines are plain Python loops over the kernels (theory/kernels.py); `njit` compiles
them where numba is installed (cached on disk, so a machine compiles once) and returns
them unchanged where it is not.
"""

import os
import sys
import threading

try:
    import numba
except ImportError:
    numba = None

AVAILABLE = numba is not None
_NOTED = set()
_LOCK = threading.Lock()
_PACKAGE_DIR = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
# The files whose functions the compiled engines inline (besides their own source).
_DEPENDENCIES = tuple(os.path.join(_PACKAGE_DIR, *p) for p in (
    ('theory', 'kernels.py'), ('theory', 'quadrature.py'),
    # The coast integrator the forecast and the maps' coast kernel step with.
    ('theory', 'coast.py'),
    # The batch engine's bounds stage inlines curvature's forced terms and calls its steps.
    ('theory', 'curvature.py'),
    # The row numbers the batch engine's stages read (compile-time constants).
    ('theory', 'rows.py')))


def _install_kernel_aware_cache():
    """
    Key the on-disk cache of this package's compiled functions on its kernels too.

    numba's cache is keyed on the source file of the compiled function alone, so an
    engine compiled against an older kernels.py (or quadrature.py) would load stale
    machine code after an edit or upgrade; these locators add the content hashes of
    _DEPENDENCIES to the stamp that numba compares. (numba internals: without them the
    default stands.)
    """
    try:
        from numba.core import caching

        def stamp(locator):
            own = super(type(locator), locator).get_source_stamp()
            deps = []
            for path in _DEPENDENCIES:
                st = os.stat(path)
                deps.append(caching._hash_source_file(path, st.st_mtime, st.st_size))
            return own, tuple(deps)

        def ours(py_file):
            return os.path.abspath(py_file).startswith(_PACKAGE_DIR + os.sep)

        # numba's own order: NUMBA_CACHE_DIR, __pycache__ beside the source, then the
        # user-wide cache (a read-only install).
        locators = []
        for base in (caching.UserProvidedCacheLocator, caching.InTreeCacheLocator,
                     caching.UserWideCacheLocator):
            def from_function(cls, py_func, py_file):
                if not ours(py_file):
                    return None
                return super(cls, cls).from_function.__func__(cls, py_func, py_file)
            locators.append(type('KernelAware' + base.__name__, (base,), {
                'get_source_stamp': stamp, 'from_function': classmethod(from_function)}))
        classes = caching.CacheImpl._locator_classes
        if not any(c.__name__.startswith('KernelAware') for c in classes):
            classes[0:0] = locators
    except (ImportError, AttributeError):
        pass


if AVAILABLE:
    _install_kernel_aware_cache()


def njit(fn=None, **options):
    """Compile fn with numba (cache=True, numpy's error model) or return it unchanged."""
    if fn is None:
        return lambda f: njit(f, **options)
    if not AVAILABLE:
        return fn
    opts = dict(cache=True, error_model='numpy')
    opts.update(options)
    return numba.njit(**opts)(fn)


def needs_compile(*dispatchers):
    """Tell whether calling these compiled functions will compile them (no cache yet)."""
    if not AVAILABLE:
        return False
    for disp in dispatchers:
        if disp.signatures:
            continue
        try:
            if not disp._cache._cache_file._load_index():
                return True
        except Exception:   # numba internals moved: assume a compile
            return True
    return False


def note_compile(what, *dispatchers, stream=None):
    """Say once per process on stderr that `what` compiles now (only if it will)."""
    with _LOCK:
        if what in _NOTED or not needs_compile(*dispatchers):
            return
        _NOTED.add(what)
    print(f'yaw-predictor: compiling {what} (once per machine, cached after) ...',
          file=stream or sys.stderr, flush=True)
