"""numpy's own LAPACK ``dgesv`` called from compiled code (numba), for np.linalg.solve bit for bit.

``np.linalg.solve(A, b)`` copies A and b into column-major buffers and calls the ``dgesv``
of the LAPACK numpy was built with (OpenBLAS, ``scipy_dgesv_64_`` in the wheels). A compiled
kernel that must give the same numbers calls that same routine the same way: this module
finds it in the process (numpy has loaded it), registers its address with LLVM under its
own name (so cached kernels link to it at load time) and wraps it in :func:`solve_into`.
"""
import ctypes
import os

import llvmlite.binding as llvm
import numpy as np
import numpy.linalg  # noqa: F401  (loads numpy's LAPACK into the process)
from llvmlite import ir
from numba import njit
from numba.core import cgutils, types
from numba.extending import intrinsic

_OPTS = dict(cache=True, nogil=True, fastmath=False, error_model='numpy')

# (symbol, integer width): numpy's ILP64 wheels first, then a plain LAPACK
_CANDIDATES = (('scipy_dgesv_64_', 64), ('dgesv_64_', 64), ('scipy_dgesv_', 32), ('dgesv_', 32))
_LINK_NAME = 'umis_numpy_dgesv'


def _loaded_libraries():
    """Paths of the shared libraries mapped into this process that may hold LAPACK."""
    paths = []
    with open('/proc/self/maps') as maps:
        for line in maps:
            path = line.split()[-1]
            name = os.path.basename(path).lower()
            if (path.startswith('/') and any(k in name for k in ('blas', 'lapack', 'mkl'))
                    and path not in paths):
                paths.append(path)
    return paths


def _solves_as_numpy(fn, bits: int) -> bool:
    """Does ``fn`` (a dgesv) give np.linalg.solve's numbers, bit for bit, on a few systems?"""
    rng = np.random.default_rng(1)
    int_t = ctypes.c_int64 if bits == 64 else ctypes.c_int32
    fn.restype = None
    for _ in range(8):
        A, b = rng.standard_normal((6, 6)), rng.standard_normal(6)
        a, x = np.asfortranarray(A).copy(order='F'), b.copy()
        ipiv = np.zeros(6, dtype=np.int64 if bits == 64 else np.int32)
        n, nrhs, info = int_t(6), int_t(1), int_t(0)
        fn(ctypes.byref(n), ctypes.byref(nrhs), a.ctypes.data_as(ctypes.c_void_p),
           ctypes.byref(n), ipiv.ctypes.data_as(ctypes.c_void_p),
           x.ctypes.data_as(ctypes.c_void_p), ctypes.byref(n), ctypes.byref(info))
        if info.value != 0 or x.tobytes() != np.linalg.solve(A, b).tobytes():
            return False
    return True


def _find_dgesv():
    """(address, integer width, where) of the dgesv that solves as numpy does."""
    found = []
    for path in _loaded_libraries():
        lib = ctypes.CDLL(path)
        for symbol, bits in _CANDIDATES:
            fn = getattr(lib, symbol, None)
            if fn is not None:
                found.append((fn, bits, f'{path}:{symbol}'))
    for fn, bits, where in found:
        if _solves_as_numpy(fn, bits):
            return ctypes.cast(fn, ctypes.c_void_p).value, bits, where
    raise ImportError("numpy's LAPACK (a dgesv that solves as np.linalg.solve) is not among "
                      f'the libraries it loaded (tried: {[w for _, _, w in found]}): the '
                      'compiled planning kernels need it')


_ADDRESS, _INT_BITS, SOURCE = _find_dgesv()
llvm.add_symbol(_LINK_NAME, _ADDRESS)
_INT = np.int64 if _INT_BITS == 64 else np.int32


@intrinsic
def _dgesv(typingctx, ints, a, ipiv, b):
    """dgesv(n, nrhs, a, lda, ipiv, b, ldb, info); ``ints`` holds n, nrhs, lda, ldb, info."""
    sig = types.void(ints, a, ipiv, b)

    def codegen(context, builder, signature, args):
        ptr = ir.IntType(8).as_pointer()
        fnty = ir.FunctionType(ir.VoidType(), [ptr] * 8)
        fn = cgutils.get_or_insert_function(builder.module, fnty, _LINK_NAME)
        data = [builder.bitcast(context.make_array(ty)(context, builder, value).data, ptr)
                for ty, value in zip(signature.args, args)]
        i_ptr = builder.bitcast(
            context.make_array(signature.args[0])(context, builder, args[0]).data,
            ir.IntType(_INT_BITS).as_pointer())
        n, nrhs, lda, ldb, info = (builder.bitcast(builder.gep(i_ptr, [ir.Constant(
            ir.IntType(32), k)]), ptr) for k in range(5))
        builder.call(fn, [n, nrhs, data[1], lda, data[2], data[3], ldb, info])
        return context.get_dummy_value()
    return sig, codegen


@njit(**_OPTS)
def solve_into(A, b, out):
    """out = np.linalg.solve(A, b) for a square A (n x n) and b (n,); False if A is singular."""
    n = A.shape[0]
    a = np.empty(n * n)
    for j in range(n):                   # column-major, as numpy linearizes it
        for i in range(n):
            a[j * n + i] = A[i, j]
    x = np.empty(n)
    for i in range(n):
        x[i] = b[i]
    ints = np.empty(5, dtype=_INT)
    ints[0], ints[1], ints[2], ints[3], ints[4] = n, 1, n, n, 0
    ipiv = np.empty(n, dtype=_INT)
    _dgesv(ints, a, ipiv, x)
    if ints[4] != 0:
        return False
    for i in range(n):
        out[i] = x[i]
    return True
