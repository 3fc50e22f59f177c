"""numpy's small matrix products, reproduced bit for bit in compiled code (numba).

numpy hands ``@`` and ``dot`` on float64 to OpenBLAS, whose kernels fuse multiply and add
(FMA) in a fixed order. The compiled kernels that replace a numpy reference (the IK, the
sampling of a Cartesian path) use these helpers so their numbers equal the reference's:

- ``A @ B`` (3x3 or 4x4, any strides): C_ij = fma(A_i(n-1) B_(n-1)j, ... fma(A_i1 B_1j, A_i0 B_0j))
- ``A @ v`` (3x3 by 3): fma(A_i2 v_2, fma(A_i0 v_0, A_i1 v_1)), OpenBLAS's gemv_t order
- ``u @ v`` and ``np.linalg.norm(v)`` (any length): a sequential fused sum from u_0 v_0

``tests/test_blas_order.py`` checks each against numpy on random inputs: a different BLAS
(another numpy build) that breaks them fails there first.
"""
import math
import sys

import numpy as np
from llvmlite import ir
from numba import njit
from numba.core import types
from numba.extending import intrinsic

_OPTS = dict(cache=True, nogil=True, fastmath=False, error_model='numpy')


@intrinsic
def fma(typingctx, a, b, c):
    """a * b + c with one rounding (llvm.fma.f64)."""
    sig = types.float64(types.float64, types.float64, types.float64)

    def codegen(context, builder, signature, args):
        dbl = ir.DoubleType()
        fn = builder.module.declare_intrinsic('llvm.fma', [dbl], ir.FunctionType(dbl, [dbl] * 3))
        return builder.call(fn, args)
    return sig, codegen


@njit(**_OPTS)
def matmul_into(A, B, C):
    """C = A @ B for square A, B (n x n), as numpy's dgemm rounds it."""
    n = A.shape[0]
    for i in range(n):
        for j in range(n):
            acc = A[i, 0] * B[0, j]
            for k in range(1, n):
                acc = fma(A[i, k], B[k, j], acc)
            C[i, j] = acc


@njit(**_OPTS)
def matvec3(A, v0, v1, v2):
    """A @ v for a 3x3 A and v = (v0, v1, v2), as numpy's dgemv rounds it: a 3-tuple."""
    return (fma(A[0, 2], v2, fma(A[0, 0], v0, A[0, 1] * v1)),
            fma(A[1, 2], v2, fma(A[1, 0], v0, A[1, 1] * v1)),
            fma(A[2, 2], v2, fma(A[2, 0], v0, A[2, 1] * v1)))


@njit(**_OPTS)
def dot3(u0, u1, u2, v0, v1, v2):
    """u @ v of two 3-vectors, as numpy's ddot rounds it."""
    return fma(u2, v2, fma(u1, v1, u0 * v0))


@njit(**_OPTS)
def norm3(x0, x1, x2):
    """np.linalg.norm of a 3-vector: sqrt(x @ x)."""
    return math.sqrt(fma(x2, x2, fma(x1, x1, x0 * x0)))


@njit(**_OPTS)
def norm_difference(x, y):
    """np.linalg.norm(x - y) of two vectors of equal length."""
    e = x[0] - y[0]
    acc = e * e
    for i in range(1, x.shape[0]):
        e = x[i] - y[i]
        acc = fma(e, e, acc)
    return math.sqrt(acc)


# CPython's exact product in math.hypot: Dekker's split up to 3.11, an FMA from 3.12 on
_FMA_TWO_PRODUCT = sys.version_info >= (3, 12)


@njit(**_OPTS)
def _two_product(x, y):
    """x y = hi + lo exactly, as CPython's mathmodule.c (dl_mul) computes it."""
    if _FMA_TWO_PRODUCT:
        z = x * y
        return z, fma(x, y, -z)
    t = x * 134217729.0                      # Veltkamp's constant 2^27 + 1 (mul12)
    xh = t - (t - x)
    t = y * 134217729.0
    yh = t - (t - y)
    xl, yl = x - xh, y - yh
    p = xh * yh
    q = xh * yl + xl * yh
    z = p + q
    return z, p - z + q + xl * yl


@njit(**_OPTS)
def hypot(a, b):
    """math.hypot(a, b) as CPython computes it (vector_norm: scaled, compensated)."""
    a, b = abs(a), abs(b)
    largest = max(a, b)
    if largest == 0.0 or not math.isfinite(largest):
        return largest
    scale = math.ldexp(1.0, -math.frexp(largest)[1])
    csum, frac1, frac2 = 1.0, 0.0, 0.0
    for x in (a * scale, b * scale):
        hi, lo = _two_product(x, x)
        total = csum + hi
        frac2 += (csum - total) + hi
        csum = total
        frac1 += lo
    h = math.sqrt(csum - 1.0 + (frac1 + frac2))
    hi, lo = _two_product(-h, h)
    total = csum + hi
    frac2 += (csum - total) + hi
    csum = total
    frac1 += lo
    h += (csum - 1.0 + (frac1 + frac2)) / (2.0 * h)     # differential correction
    return h / scale


@njit(**_OPTS)
def _fmod(x, y):
    return np.fmod(x, y)         # exact, C's fmod


@njit(**_OPTS)
def py_remainder(x, y):
    """math.remainder(x, y) for finite x and y > 0, as CPython computes it (exact)."""
    absx = abs(x)
    m = _fmod(absx, y)
    c = y - m
    if m < c:
        r = m
    elif m > c:
        r = -c
    else:                                   # half way: to the even multiple
        r = m - 2.0 * _fmod(0.5 * (absx - m), y)
    return math.copysign(1.0, x) * r


@njit(**_OPTS)
def np_remainder(x, y):
    """np.remainder(x, y) of two floats (numpy's npy_divmod: the sign of y)."""
    mod = _fmod(x, y)
    if mod != 0.0:
        if (y < 0.0) != (mod < 0.0):
            mod += y
    else:
        mod = math.copysign(0.0, y)
    return mod
