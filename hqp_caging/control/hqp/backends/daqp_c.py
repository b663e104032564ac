"""DAQP's C entry point ``daqp_quadprog`` called directly, for the one-call hierarchical solve.

``daqp.solve`` converts every argument to a typed memoryview, parses twenty
keyword settings, allocates its outputs and builds an ``info`` dictionary on
every call: on this project's small stacks (4 variables, 20-40 rows) work of
the order of the solve itself (docs/solvers.md). :class:`DaqpDirect` makes the
same C call through :mod:`ctypes` with its structs, settings and output
buffers allocated once: the same function on the same inputs and settings,
so the same answer bit for bit.

The structs' layouts are not published by the installed package (its
``.pxd`` is not shipped), so the direct call is used only when every check
below passes, and ``daqp.solve`` otherwise:

* the installed version is one whose layout was verified
  (:data:`VERIFIED_VERSIONS`: ``DAQPProblem`` = 3 ints, 7 pointers, 2 ints;
  ``DAQPResult`` = 2 pointers, 2 doubles, 3 ints, 2 doubles);
* the settings filled by the library's own ``daqp_default_settings`` hold the
  defaults that ``daqp.Model().settings`` reports at the offsets read and
  written here (``primal_tol`` first, ``dual_tol`` second, ``rho_soft`` the
  eleventh field);
* a probe problem (a saturated two-level stack) gives the same solution,
  objective, exit flag, iteration count and multipliers as ``daqp.solve``.

Only the call that :class:`~hqp_caging.control.hqp.backends.daqp_hier.DaqpHierarchicalSolver`
makes is supported: no cost matrix (a least-distance problem), no simple
bounds, no warm start. An instance is not thread-safe (its buffers are shared
between calls).
"""

from __future__ import annotations

import ctypes
import importlib.metadata
import logging
import struct
from typing import Any

import numpy as np

from hqp_caging._types import FloatArray, IntArray

__all__ = ["VERIFIED_VERSIONS", "DaqpDirect"]

log = logging.getLogger(__name__)

#: daqp releases whose struct layouts match the ones below (checked bit for
#: bit against ``daqp.solve``).
VERIFIED_VERSIONS = frozenset({"0.11.0"})

_PRIMAL_TOL_OFFSET = 0  # bytes, in DAQPSettings
_DUAL_TOL_OFFSET = 8
_RHO_SOFT_OFFSET = 72
_SETTINGS_BYTES = 512  # more than the struct (136 bytes in 0.11.0)
_PAD = 256  # zeroed bytes after each struct, in case a later field is read


class _Problem(ctypes.Structure):
    _fields_ = [
        ("n", ctypes.c_int),
        ("m", ctypes.c_int),
        ("ms", ctypes.c_int),
        ("H", ctypes.c_void_p),
        ("f", ctypes.c_void_p),
        ("A", ctypes.c_void_p),
        ("bupper", ctypes.c_void_p),
        ("blower", ctypes.c_void_p),
        ("sense", ctypes.c_void_p),
        ("break_points", ctypes.c_void_p),
        ("nh", ctypes.c_int),
        ("problem_type", ctypes.c_int),
        ("pad", ctypes.c_char * _PAD),
    ]


class _Result(ctypes.Structure):
    _fields_ = [
        ("x", ctypes.c_void_p),
        ("lam", ctypes.c_void_p),
        ("fval", ctypes.c_double),
        ("soft_slack", ctypes.c_double),
        ("exitflag", ctypes.c_int),
        ("iter", ctypes.c_int),
        ("nodes", ctypes.c_int),
        ("solve_time", ctypes.c_double),
        ("setup_time", ctypes.c_double),
        ("pad", ctypes.c_char * _PAD),
    ]


_F64 = np.dtype(np.float64)
_INTC = np.dtype(np.intc)
_char_from_buffer = ctypes.c_char.from_buffer
_addressof = ctypes.addressof


def _address(arr: Any) -> int:
    """Address of a writable C-contiguous array's first element (raises otherwise)."""
    return _addressof(_char_from_buffer(arr))


class DaqpDirect:
    """``daqp_quadprog`` on ``lb <= M x <= ub`` with senses and break points, no cost matrix.

    Args:
        primal_tol: DAQP's primal feasibility tolerance.
        rho_soft: DAQP's proximal weight of soft constraints.

    Attributes:
        available: False when a check of the module docstring failed (then
            :meth:`solve` must not be called; use ``daqp.solve``).
    """

    def __init__(self, primal_tol: float, rho_soft: float) -> None:
        self.primal_tol = primal_tol
        self.rho_soft = rho_soft
        self.available = False
        self._problem = _Problem()
        self._result = _Result()
        self._settings = ctypes.create_string_buffer(_SETTINGS_BYTES)
        self._x = np.zeros(0)
        self._lam = np.zeros(0)
        self._cached: dict[int, tuple[np.ndarray[Any, Any], int]] = {}
        self._last_sense: IntArray | None = None
        self._last_breaks: IntArray | None = None
        try:
            self.available = self._load()
        except (OSError, AttributeError, ValueError, TypeError, ImportError) as exc:
            log.info("DAQP direct call unavailable: %s", exc)
            self.available = False

    @property
    def settings_address(self) -> int:
        """Address of the DAQP settings struct that every call uses."""
        return _addressof(self._settings)

    def _load(self) -> bool:
        import daqp

        version = importlib.metadata.version("daqp")
        if version not in VERIFIED_VERSIONS:
            log.info("DAQP %s: struct layout not verified, using daqp.solve", version)
            return False
        lib = ctypes.CDLL(daqp.__file__)
        lib.daqp_default_settings.restype = None
        lib.daqp_default_settings.argtypes = [ctypes.c_void_p]
        lib.daqp_default_settings(self._settings)
        defaults = daqp.Model().settings
        raw = self._settings.raw
        for key, offset in (
            ("primal_tol", _PRIMAL_TOL_OFFSET),
            ("dual_tol", _DUAL_TOL_OFFSET),
            ("rho_soft", _RHO_SOFT_OFFSET),
        ):
            if struct.unpack_from("d", raw, offset)[0] != defaults[key]:
                log.info("DAQP settings layout differs at %s, using daqp.solve", key)
                return False
        struct.pack_into("d", self._settings, _PRIMAL_TOL_OFFSET, self.primal_tol)
        struct.pack_into("d", self._settings, _RHO_SOFT_OFFSET, self.rho_soft)
        fn = lib.daqp_quadprog
        fn.restype = None
        # Without argtypes, the pointers go as prebuilt c_void_p objects (the
        # cheapest ctypes call).
        self._fn = fn
        self._args = (
            ctypes.c_void_p(_addressof(self._result)),
            ctypes.c_void_p(_addressof(self._problem)),
            ctypes.c_void_p(_addressof(self._settings)),
        )
        self._problem.problem_type = 0
        self._problem.H = None
        self._problem.f = None
        return self._probe(daqp)

    def _buffers(self, n: int, m: int) -> None:
        if self._x.size != n:
            self._x = np.zeros(n)
            self._result.x = _address(self._x)
        if self._lam.size < m:
            self._lam = np.zeros(max(m, 64))
            self._result.lam = _address(self._lam)

    def _probe(self, daqp: Any) -> bool:
        """Compare one saturated two-level stack with ``daqp.solve``, field by field."""
        ang = np.linspace(0.0, 2.0 * np.pi, 8, endpoint=False)
        G = np.zeros((16, 4))
        G[:8, 0], G[:8, 1], G[8:, 2], G[8:, 3] = np.cos(ang), np.sin(ang), np.cos(ang), np.sin(ang)
        M = np.vstack([G, [[1.0, 0.0, 1.0, 0.0], [0.0, 1.0, 0.0, 1.0], [1.0, 0.0, -1.0, 0.0]]])
        ub = np.concatenate([np.full(16, 1.4), [5.0, -4.0, 0.5]])
        lb = np.concatenate([np.full(16, -np.inf), [5.0, -4.0, -np.inf]])
        sense = np.array([0] * 16 + [8] * 3, dtype=np.intc)
        breaks = np.array([16, 18, 19], dtype=np.intc)
        x_ref, fval, flag, info = daqp.solve(
            None, None, M, ub, lb, sense, breaks, primal_tol=self.primal_tol, rho_soft=self.rho_soft
        )
        out = self.solve(M, ub, lb, sense, breaks)
        if out is None:
            return False
        x, flag_c = out
        res = self._result
        same = (
            x.tobytes() == np.asarray(x_ref).tobytes()
            and flag_c == flag
            and res.fval == fval
            and res.iter == info["iterations"]
            and self._lam[: ub.size].tobytes() == np.asarray(info["lam"]).tobytes()
        )
        if not same:
            log.info("DAQP direct call differs from daqp.solve on the probe, using daqp.solve")
        return same

    def _cached_address(self, arr: IntArray) -> int:
        """Address of a long-lived array (the cached senses and break points), remembered."""
        hit = self._cached.get(id(arr))
        if hit is not None and hit[0] is arr:
            return hit[1]
        if len(self._cached) > 1024:
            self._cached.clear()
        addr = _address(arr)
        self._cached[id(arr)] = (arr, addr)  # the reference keeps the id unique
        return addr

    def _structure(self, m: int, n: int, sense: IntArray, breaks: IntArray) -> bool:
        """Set the problem's sizes, senses and break points; False if they do not fit."""
        if (
            sense is self._last_sense
            and breaks is self._last_breaks
            and m == self._problem.m
            and n == self._x.size
        ):
            return True
        if (
            m == 0
            or sense.shape != (m,)
            or sense.dtype is not _INTC
            or breaks.dtype is not _INTC
            or breaks.ndim != 1
        ):
            return False
        try:
            sense_at = self._cached_address(sense)
            nh = breaks.shape[0]
            breaks_at = self._cached_address(breaks) if nh else None
        except (TypeError, ValueError, BufferError):  # read-only or not C-contiguous
            return False
        if self._x.size != n or self._lam.size < m:
            self._buffers(n, m)
        qp = self._problem
        qp.n = n
        qp.m = m
        qp.ms = 0
        qp.sense = sense_at
        qp.break_points = breaks_at
        qp.nh = nh
        self._last_sense = sense
        self._last_breaks = breaks
        return True

    def solve(
        self, M: FloatArray, ub: FloatArray, lb: FloatArray, sense: IntArray, breaks: IntArray
    ) -> tuple[FloatArray, int] | None:
        """``(x, exitflag)`` of ``daqp_quadprog`` (``x`` a new array), or None.

        ``M`` (m x n), ``ub``, ``lb`` (m,) float64 and ``sense`` (m,),
        ``breaks`` intc, all C-contiguous and writable (DAQP does not write
        them), m >= 1; None (nothing solved) when the arrays do not fit that.
        """
        m, n = M.shape
        if (
            ub.shape != (m,)
            or lb.shape != (m,)
            or M.dtype is not _F64
            or ub.dtype is not _F64
            or lb.dtype is not _F64
            or not self._structure(m, n, sense, breaks)
        ):
            return None
        qp = self._problem
        try:
            qp.A = _address(M)
            qp.bupper = _address(ub)
            qp.blower = _address(lb)
        except (TypeError, ValueError, BufferError):  # read-only or not C-contiguous
            return None
        self._fn(*self._args)
        return self._x.copy(), self._result.exitflag

    def solve_packed(
        self, buf: FloatArray, m: int, n: int, sense: IntArray, breaks: IntArray
    ) -> tuple[FloatArray, int] | None:
        """As :meth:`solve`, with ``M``, ``ub`` and ``lb`` laid out in one flat buffer.

        ``buf`` = ``[M (m x n, row-major) | ub (m) | lb (m)]``, float64,
        writable, of exactly ``(n + 2) m`` entries.
        """
        if buf.dtype is not _F64 or buf.shape != ((n + 2) * m,):
            return None
        if not (
            sense is self._last_sense
            and breaks is self._last_breaks
            and m == self._problem.m
            and n == self._x.size
        ) and not self._structure(m, n, sense, breaks):
            return None
        try:
            at = _address(buf)
        except (TypeError, ValueError, BufferError):  # read-only or not C-contiguous
            return None
        qp = self._problem
        qp.A = at
        at += 8 * n * m
        qp.bupper = at
        qp.blower = at + 8 * m
        self._fn(*self._args)
        return self._x.copy(), self._result.exitflag
