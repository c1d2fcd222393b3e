"""kriging.lapack (GIL-free dpotrf/dpotri/dtrtri) against scipy.linalg.lapack's wrappers."""

import numpy as np
import pytest
from scipy.linalg import lapack

from kriging.lapack import potrf_lower, potri_lower, trtri_lower


@pytest.mark.parametrize("m", [1, 7, 300, 600])
def test_same_as_scipy_wrappers_reading_only_the_lower_triangle(m):
    rng = np.random.default_rng(m)
    B = rng.standard_normal((m, m))
    A = np.asfortranarray(B @ B.T + m * np.eye(m))
    junk = A.copy(order="F")
    junk[np.triu_indices(m, 1)] = np.nan            # never read
    C, info = potrf_lower(junk)
    Cr, info_r = lapack.dpotrf(A, lower=1, clean=1)
    assert info == info_r == 0
    assert C is junk                                 # in place
    np.testing.assert_array_equal(C, Cr)             # upper triangle zeroed, as clean=1
    Ri, info = potri_lower(C.copy(order="F"))
    Rr, _ = lapack.dpotri(Cr, lower=1)
    assert info == 0
    np.testing.assert_array_equal(np.tril(Ri), np.tril(Rr))
    np.testing.assert_allclose(np.tril(Ri) + np.tril(Ri, -1).T, np.linalg.inv(A), rtol=1e-8, atol=1e-12)
    Ci, info = trtri_lower(C)
    assert info == 0
    np.testing.assert_array_equal(Ci, lapack.dtrtri(Cr, lower=1)[0])
    np.testing.assert_array_equal(C, Cr)             # trtri left its input alone


def test_not_positive_definite_reports_the_column():
    A = np.asfortranarray(np.diag([1.0, 2.0, -1.0, 4.0]))
    assert potrf_lower(A.copy(order="F"))[1] == lapack.dpotrf(A, lower=1)[1] == 3


def test_c_ordered_or_read_only_input_is_copied_not_refused():
    rng = np.random.default_rng(1)
    B = rng.standard_normal((50, 50))
    A = np.ascontiguousarray(B @ B.T + 50 * np.eye(50))
    A.setflags(write=False)
    C, info = potrf_lower(A)
    assert info == 0 and C is not A
    np.testing.assert_allclose(C @ C.T, A, rtol=1e-12)
