"""psmscene.jit: numba's BLAS check without importing the package scipy.linalg (issue 13)."""

from __future__ import annotations

import subprocess
import sys


def _python(code: str) -> None:
    subprocess.run([sys.executable, "-c", code], check=True)


def test_a_kernel_loads_without_scipy_linalg_and_blas_still_works() -> None:
    _python(
        "import sys\n"
        "import numpy as np\n"
        "from psmscene.jit import CYTHON_BLAS, nb\n"
        "assert CYTHON_BLAS in sys.modules and 'scipy.linalg' not in sys.modules\n"
        "@nb.njit\n"
        "def dot(a, b):\n"
        "    return np.dot(a, b)\n"
        "a = np.arange(6.0).reshape(2, 3)\n"
        "assert np.array_equal(dot(a, a.T), a @ a.T)\n"  # BLAS through the preloaded module
        "import numba.np.arraymath\n"
        "assert numba.np.arraymath._HAVE_BLAS\n"
        "assert 'scipy.linalg' not in sys.modules\n"
        "import scipy.linalg\n"  # the package itself still imports, with the same module
        "import scipy.linalg.cython_blas as blas\n"
        "assert blas is sys.modules[CYTHON_BLAS]\n"
        "assert np.allclose(scipy.linalg.solve(np.eye(2) * 2.0, np.ones(2)), 0.5)\n"
    )


def test_preload_is_a_no_op_once_scipy_linalg_is_imported() -> None:
    _python(
        "import scipy.linalg\n"
        "from psmscene.jit import preload_cython_blas\n"
        "assert preload_cython_blas() is False\n"
    )
