"""numba for the package's compiled kernels, with a cheaper start-up (issue 13).

Every module with kernels imports numba from here (``from psmscene.jit import nb``). The
first kernel a process loads from numba's cache makes numba import its whole library of
implementations, and one of them (``numba.np.arraymath``) checks that BLAS is there by
importing ``scipy.linalg.cython_blas`` -- and with it the package ``scipy.linalg``, whose
``__init__`` imports most of scipy's linear algebra, about 0.2 s of every run here (none
of which the run uses). :func:`preload_cython_blas` loads that one extension module, the
genuine one from scipy's own folder, under its own name before that, so numba finds it in
``sys.modules`` and the package's ``__init__`` is never run for it. Everything else is
unchanged: ``import scipy.linalg`` later runs the package as always and uses the same
module (its ``cython_blas`` is then only reachable as a module, ``import
scipy.linalg.cython_blas``, not as an attribute of the package), and numba's BLAS calls
find their functions in it.
"""

from __future__ import annotations

import importlib.machinery
import importlib.util
import sys
from pathlib import Path

import numba as nb
from numba import njit

__all__ = ["nb", "njit", "preload_cython_blas"]

CYTHON_BLAS = "scipy.linalg.cython_blas"


def preload_cython_blas() -> bool:
    """Load ``scipy.linalg.cython_blas`` without running ``scipy/linalg/__init__.py``
    (module doc). True if it was loaded now; False when it was already there, when
    ``scipy.linalg`` itself was, or when it could not be found or loaded (numba then
    imports it its own way)."""
    if CYTHON_BLAS in sys.modules or "scipy.linalg" in sys.modules:
        return False
    try:
        import scipy

        finder = importlib.machinery.FileFinder(
            str(Path(scipy.__file__).parent / "linalg"),
            (importlib.machinery.ExtensionFileLoader, importlib.machinery.EXTENSION_SUFFIXES),
        )
        spec = finder.find_spec(CYTHON_BLAS)
        if spec is None or spec.loader is None:
            return False
        module = importlib.util.module_from_spec(spec)
        sys.modules[CYTHON_BLAS] = module
        spec.loader.exec_module(module)
    except Exception:
        sys.modules.pop(CYTHON_BLAS, None)
        return False
    return True


preload_cython_blas()
