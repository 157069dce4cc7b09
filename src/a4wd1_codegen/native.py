"""Zero-copy calls of the compiled generated C through ctypes, for the hot loops.

``casadi.external`` converts every numpy argument to a CasADi matrix element by element, which
for a block of 1000 RK4 steps costs several times the steps themselves. Here the generated
``rk4_chunk`` (CasADi's calling convention: ``f(arg, res, iw, w, mem)``) is called with pointers
into numpy buffers laid out as CasADi expects them (column-major = numpy C-order of the
transpose), so nothing is copied. ctypes releases the GIL during the call, so threads run in
parallel; each thread gets its own work arrays.
"""

from __future__ import annotations

import ctypes
import threading
from functools import cache
from pathlib import Path

import numpy as np

from .artifacts import c_symbol, compile_library, library_ok
from .errors import StaleArtifactError

_INT = ctypes.c_longlong  # casadi_int in the generated code
_DP = ctypes.POINTER(ctypes.c_double)


class NativeFunction:
    """One generated C function, called on numpy buffers without copies."""

    def __init__(self, lib: ctypes.CDLL, name: str, symbol: str | None = None):
        self.name = name
        name = symbol or name
        self._f = getattr(lib, name)
        self._f.restype = ctypes.c_int
        self._f.argtypes = [ctypes.POINTER(ctypes.c_void_p), ctypes.POINTER(ctypes.c_void_p),
                            ctypes.POINTER(_INT), _DP, ctypes.c_int]
        work = getattr(lib, f"{name}_work")
        sz = [_INT() for _ in range(4)]
        work(*[ctypes.byref(v) for v in sz])
        self.sz_arg, self.sz_res, self.sz_iw, self.sz_w = (int(v.value) for v in sz)
        self.symbol = name
        n_in, n_out = getattr(lib, f"{name}_n_in"), getattr(lib, f"{name}_n_out")
        n_in.restype = n_out.restype = _INT
        self.n_in, self.n_out = int(n_in()), int(n_out())
        self.nnz_in = [self._nnz(lib, "in", i) for i in range(self.n_in)]
        self.nnz_out = [self._nnz(lib, "out", i) for i in range(self.n_out)]
        self._local = threading.local()

    def _nnz(self, lib: ctypes.CDLL, kind: str, i: int) -> int:
        """Entries of input/output ``i``, from the generated sparsity pattern [nrow, ncol, colind..., row...]."""
        sp_fn = getattr(lib, f"{self.symbol}_sparsity_{kind}")
        sp_fn.restype = ctypes.POINTER(_INT)
        sp_fn.argtypes = [_INT]
        pat = sp_fn(i)
        nrow, ncol = int(pat[0]), int(pat[1])
        if int(pat[2]) == 1:  # CasADi's compact form of a dense pattern: {nrow, ncol, 1}
            return nrow * ncol
        return int(pat[2 + ncol])  # colind[ncol] = nnz

    def _check(self, arrays: list[np.ndarray], sizes: list[int], what: str, writable: bool) -> None:
        if len(arrays) != len(sizes):
            raise ValueError(f"{self.name}: {len(arrays)} {what}s given, expected {len(sizes)}")
        for i, (a, n) in enumerate(zip(arrays, sizes)):
            if not isinstance(a, np.ndarray) or a.dtype != np.float64 or not a.flags.c_contiguous:
                raise ValueError(f"{self.name}: {what} {i} must be a C-contiguous float64 numpy array")
            if a.size != n:
                raise ValueError(f"{self.name}: {what} {i} has {a.size} entries, expected {n}")
            if writable and not a.flags.writeable:
                raise ValueError(f"{self.name}: {what} {i} is read-only")

    def _work(self):
        loc = self._local
        if not hasattr(loc, "w"):
            loc.arg = (ctypes.c_void_p * max(self.sz_arg, 1))()
            loc.res = (ctypes.c_void_p * max(self.sz_res, 1))()
            loc.iw = (_INT * max(self.sz_iw, 1))()
            loc.w = np.zeros(max(self.sz_w, 1))
            loc.wp = loc.w.ctypes.data_as(_DP)
        return loc

    def addresses(self, inputs: list[np.ndarray], outputs: list[np.ndarray]) -> tuple[list[int], list[int]]:
        """Check the buffers once (as :meth:`__call__` does) and return their addresses, for a
        loop that calls :meth:`call_at` on them, or on offsets inside them, many times."""
        self._check(inputs, self.nnz_in, "input", False)
        self._check(outputs, self.nnz_out, "output", True)
        return [a.ctypes.data for a in inputs], [a.ctypes.data for a in outputs]

    def call_at(self, in_addrs: list[int], out_addrs: list[int]) -> None:
        """Evaluate on buffers given by address: no checks here. Only for addresses inside
        buffers that :meth:`addresses` checked, each with the entries the function reads or writes."""
        loc = self._work()
        for i, a in enumerate(in_addrs):
            loc.arg[i] = a
        for i, a in enumerate(out_addrs):
            loc.res[i] = a
        if self._f(loc.arg, loc.res, loc.iw, loc.wp, 0) != 0:
            raise RuntimeError(f"generated function {self.name} returned an error")

    def __call__(self, inputs: list[np.ndarray], outputs: list[np.ndarray]) -> None:
        """Evaluate with ``inputs`` and write into ``outputs``: float64 buffers, each laid out
        column-major for its CasADi shape (a numpy (cols, rows) C-contiguous array or view).

        Every buffer's type, layout and size is checked first (``ValueError``): a wrong one
        would make the C read or write out of bounds."""
        self._check(inputs, self.nnz_in, "input", False)
        self._check(outputs, self.nnz_out, "output", True)
        loc = self._work()
        for i, a in enumerate(inputs):
            loc.arg[i] = a.ctypes.data
        for i, a in enumerate(outputs):
            loc.res[i] = a.ctypes.data
        if self._f(loc.arg, loc.res, loc.iw, loc.wp, 0) != 0:
            raise RuntimeError(f"generated function {self.name} returned an error")


@cache
def native_library(model: str = "paper") -> ctypes.CDLL:
    path: Path = compile_library(model)
    if not library_ok(path):  # checked again right before loading: never load a damaged file
        raise StaleArtifactError(f"the compiled library {path} does not match its recorded hash; delete it")
    try:
        return ctypes.CDLL(str(path))
    except OSError as exc:
        raise StaleArtifactError(f"cannot load the compiled library {path}: {exc}") from None


@cache
def native_function(name: str, model: str = "paper") -> NativeFunction:
    return NativeFunction(native_library(model), name, c_symbol(model, name))


def evaluate(F, name: str, *inputs: np.ndarray) -> list[np.ndarray]:
    """The outputs of ``F[name]`` at ``inputs``, each flat (column-major): through ctypes on the
    ``c`` backend (about 6 times faster than ``casadi.external`` for one call), else the VM."""
    if F.backend == "c":
        fn = native_function(name, F.model)
        outs = [np.empty(n) for n in fn.nnz_out]
        fn([as_buffer(a).reshape(-1) for a in inputs], outs)
        return outs
    return [np.asarray(o).reshape(-1, order="F") for o in F[name].call([np.asarray(a, dtype=float) for a in inputs])]


def as_buffer(a: np.ndarray) -> np.ndarray:
    """A float64 C-contiguous array (a copy only if needed)."""
    return np.ascontiguousarray(a, dtype=np.float64)
