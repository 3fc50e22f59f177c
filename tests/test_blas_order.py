"""The compiled helpers that reproduce numpy's small products and Python's math, bit for bit."""
import math

import numpy as np

from umis_control.model import _blas_order as b


def test_products_round_as_numpy_does():
    rng = np.random.default_rng(7)
    for _ in range(2000):
        scale = rng.choice([1e-6, 1.0, 1e3], size=(4, 4))
        A, B = rng.standard_normal((4, 4)) * scale, rng.standard_normal((4, 4))
        for X, Y in ((A, B), (A[:3, :3], B[:3, :3].T), (A[:3, :3].T, B[:3, :3])):
            C = np.empty(X.shape)
            b.matmul_into(X, Y, C)
            assert C.tobytes() == (X @ Y).tobytes()
        v = rng.standard_normal(3)
        assert b.matvec3(A[:3, :3], *v) == tuple(A[:3, :3] @ v)
        assert b.dot3(*A[0, :3], *v) == A[0, :3] @ v
        assert b.norm3(*v) == np.linalg.norm(v)
        assert b.norm_difference(A[0], B[0]) == np.linalg.norm(A[0] - B[0])


def test_hypot_and_remainders_as_python_and_numpy():
    rng = np.random.default_rng(8)
    for x, y in rng.standard_normal((20000, 2)) * rng.choice([1e-9, 1.0, 1e4], (20000, 2)):
        assert b.hypot(x, y) == math.hypot(x, y)
        assert b.py_remainder(x, 2 * math.pi) == math.remainder(x, 2 * math.pi)
        assert b.np_remainder(x, 2 * math.pi) == np.remainder(x, 2 * math.pi)
    for x in (0.0, -0.0, math.pi, -math.pi, 3 * math.pi, 2 * math.pi):
        assert b.py_remainder(x, 2 * math.pi) == math.remainder(x, 2 * math.pi)
        assert b.np_remainder(x, 2 * math.pi) == np.remainder(x, 2 * math.pi)


def test_compiled_solve_is_numpys_solve():
    from umis_control.model import _lapack
    rng = np.random.default_rng(9)
    out = np.empty(6)
    for _ in range(3000):
        A = rng.standard_normal((6, 6)) * rng.choice([1e-4, 1.0, 1e4], (6, 6))
        b_ = rng.standard_normal(6)
        assert _lapack.solve_into(A, b_, out)
        assert out.tobytes() == np.linalg.solve(A, b_).tobytes()
    assert not _lapack.solve_into(np.ones((6, 6)), b_, out)        # singular: numpy raises
