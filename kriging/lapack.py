"""The three LAPACK routines of the likelihood and the cross-validation, called so that they
release the GIL: Cholesky factor (``dpotrf``), inverse from it (``dpotri``) and inverse of a
triangular factor (``dtrtri``), all on the lower triangle, in place.

``scipy.linalg.lapack``'s wrappers hold the GIL for the whole call: two model fits in two
threads (:func:`kriging.select`, ``diagnose``) then factorise one after the other
(m = 2,218: two ``dpotrf`` in two threads took 1.8x one, two ``dpotri`` 2.1x).  The same
routines of ``scipy.linalg.cython_lapack`` (the LAPACK scipy itself links, whatever it is),
called through ``ctypes`` (which releases the GIL around a foreign call), run side by side:
1.07x one.  Where those entry points cannot be had, the ``scipy.linalg.lapack`` wrappers are
used, with the same results.
"""

from __future__ import annotations

import ctypes

import numpy as np
from scipy.linalg import lapack

__all__ = ["potrf_lower", "potri_lower", "trtri_lower"]

_INT_P = ctypes.POINTER(ctypes.c_int)
_CHAR_P = ctypes.c_char_p
_DATA = ctypes.c_void_p
#: Fortran signatures (all arguments by reference) of the routines used.
_SIGNATURES = {
    "dpotrf": (_CHAR_P, _INT_P, _DATA, _INT_P, _INT_P),                    # uplo, n, a, lda, info
    "dpotri": (_CHAR_P, _INT_P, _DATA, _INT_P, _INT_P),                    # uplo, n, a, lda, info
    "dtrtri": (_CHAR_P, _CHAR_P, _INT_P, _DATA, _INT_P, _INT_P),           # uplo, diag, n, a, lda, info
}
_FUNCS: dict = {}


def _routine(name: str):
    """The ``ctypes`` function of ``scipy.linalg.cython_lapack``'s ``name``, or None."""
    if name not in _FUNCS:
        try:
            from scipy.linalg import cython_lapack

            capsule = cython_lapack.__pyx_capi__[name]
            get_name = ctypes.pythonapi.PyCapsule_GetName
            get_name.restype, get_name.argtypes = ctypes.c_char_p, [ctypes.py_object]
            get_ptr = ctypes.pythonapi.PyCapsule_GetPointer
            get_ptr.restype, get_ptr.argtypes = ctypes.c_void_p, [ctypes.py_object, ctypes.c_char_p]
            ptr = get_ptr(capsule, get_name(capsule))
            _FUNCS[name] = ctypes.CFUNCTYPE(None, *_SIGNATURES[name])(ptr) if ptr else None
        except Exception:          # pragma: no cover - another scipy build: the wrappers serve
            _FUNCS[name] = None
    return _FUNCS[name]


def _fortran(A: np.ndarray) -> np.ndarray:
    if A.dtype != np.float64 or not A.flags.f_contiguous or not A.flags.writeable:
        return np.array(A, dtype=np.float64, order="F")
    return A


def _call(name: str, A: np.ndarray, *flags: bytes) -> int:
    n = ctypes.c_int(A.shape[0])
    info = ctypes.c_int(0)
    _routine(name)(*flags, ctypes.byref(n), A.ctypes.data, ctypes.byref(n), ctypes.byref(info))
    return info.value


def _zero_upper(A: np.ndarray, block: int = 256) -> None:
    """Set the strictly upper triangle of the square F-ordered ``A`` to 0 (column blocks)."""
    m = A.shape[0]
    for a in range(0, m, block):
        b = min(m, a + block)
        A[:a, a:b] = 0.0
        A[a:b, a:b] = np.tril(A[a:b, a:b])


def potrf_lower(A: np.ndarray) -> tuple[np.ndarray, int]:
    """Lower Cholesky factor of the symmetric ``A`` (only its lower triangle is read),
    overwriting ``A`` when it is F-ordered float64; the upper triangle of the result is 0.
    Returns ``(C, info)`` as LAPACK (``info > 0``: not positive definite at that column)."""
    if _routine("dpotrf") is None or A.shape[0] == 0:
        return lapack.dpotrf(A, lower=1, clean=1, overwrite_a=1)
    A = _fortran(A)
    info = _call("dpotrf", A, b"L")
    _zero_upper(A)
    return A, info


def potri_lower(C: np.ndarray) -> tuple[np.ndarray, int]:
    """Lower triangle of ``(C C^T)^-1`` from the lower factor ``C``, overwriting ``C`` when it
    is F-ordered float64 (its upper triangle is left as it was).  Returns ``(Rinv, info)``."""
    if _routine("dpotri") is None or C.shape[0] == 0:
        return lapack.dpotri(C, lower=1, overwrite_c=1)
    C = _fortran(C)
    return C, _call("dpotri", C, b"L")


def trtri_lower(C: np.ndarray) -> tuple[np.ndarray, int]:
    """Inverse of the lower-triangular ``C`` (a new array; its upper triangle is 0 when
    ``C``'s is).  Returns ``(Ci, info)``."""
    if _routine("dtrtri") is None or C.shape[0] == 0:
        return lapack.dtrtri(C, lower=1)
    Ci = np.array(C, dtype=np.float64, order="F")
    return Ci, _call("dtrtri", Ci, b"L", b"N")
