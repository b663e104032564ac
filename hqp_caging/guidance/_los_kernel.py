"""The compiled (numba) line-of-sight reference: the projection and the references in one call.

Imported only by :mod:`hqp_caging.guidance.los` when numba is installed. The
kernel runs :func:`~hqp_caging.guidance.los.los_reference`'s arithmetic (with
:meth:`~hqp_caging.guidance.path.Path.project_parts`,
:meth:`~hqp_caging.guidance.path.Segment.closest`,
:meth:`~hqp_caging.guidance.path.Segment.point`,
:meth:`~hqp_caging.guidance.los.SpeedProfile.speed` and
:func:`~hqp_caging.interfaces.geometry.wrap_angle`) with the same operations
in the same order, compiled without ``fastmath`` (no fused multiply-adds, no
reassociation), so its results are the same bit for bit:

* ``math.hypot`` and ``math.dist`` are not the C library's ``hypot`` in
  CPython: :func:`py_hypot` repeats CPython 3.11's ``vector_norm`` (scaling by
  a power of two, Veltkamp splitting, three compensated accumulators, one
  differential correction);
* Python's float ``%`` (:func:`_py_mod`), ``math.remainder``
  (:func:`_py_remainder`) and two-argument ``min`` / ``max`` (which keep the
  first argument unless the second is strictly smaller / larger) are written
  out; ``sin``, ``cos``, ``atan2``, ``pow`` and ``sqrt`` are the C library's,
  as CPython's are.

Input ``data`` (float64, :attr:`~hqp_caging.guidance.path.Path.packed`):
``[0]`` the number of segments n, ``[1]`` the path's length [m], then the
n + 1 segment starts [m], then per segment :data:`SEGMENT_WORDS` floats:
start x, y [m], start heading [rad], curvature [1/m], length [m], straight
(1.0 / 0.0), the start heading's cosine and sine, and for an arc its
circle's centre x, y [m], radius [m], start angle seen from the centre [rad]
and lap length [m] (zeros for a line).

Output: the 13 numbers of a
:class:`~hqp_caging.guidance.los.GuidanceReference` in its field order, the
points' coordinates in place of the tuples: s, point x, y, velocity x, y,
orientation, orientation rate, course, course rate, speed, path heading,
curvature, cross-track, to go, aim x, y (16 floats). Cached next to this
file (``cache=True``).
"""

from __future__ import annotations

import math

import numba
import numpy as np

from hqp_caging._jit import light_cache_load

__all__ = ["HEAD_WORDS", "SEGMENT_WORDS", "los_kernel", "py_hypot", "virtual_kernel"]

#: Words before the segment starts.
HEAD_WORDS = 2
#: Words per segment after the starts.
SEGMENT_WORDS = 13

_T27 = 134217729.0  # Veltkamp's constant, 2**27 + 1
_TWO_PI = 2.0 * math.pi


@numba.njit(cache=True, nogil=True, inline="always")
def _py_min(a: float, b: float) -> float:  # pragma: no cover - compiled
    """Python's ``min(a, b)``: ``a`` unless ``b < a``."""
    return b if b < a else a


@numba.njit(cache=True, nogil=True, inline="always")
def _py_max(a: float, b: float) -> float:  # pragma: no cover - compiled
    """Python's ``max(a, b)``: ``a`` unless ``b > a``."""
    return b if b > a else a


@numba.njit(cache=True, nogil=True, inline="always")
def _py_mod(x: float, y: float) -> float:  # pragma: no cover - compiled
    """Python's float ``x % y`` (CPython's ``float_rem``: the sign of ``y``)."""
    mod: float = np.fmod(x, y)
    if mod != 0.0:
        if (y < 0.0) != (mod < 0.0):
            mod += y
    else:
        mod = math.copysign(0.0, y)
    return mod


@numba.njit(cache=True, nogil=True, inline="always")
def _py_remainder(x: float, y: float) -> float:  # pragma: no cover - compiled
    """``math.remainder(x, y)``, finite x and finite non-zero y (CPython's ``m_remainder``)."""
    absx = abs(x)
    absy = abs(y)
    m: float = np.fmod(absx, absy)
    c = absy - m
    if m < c:
        r = m
    elif m > c:
        r = -c
    else:
        half: float = np.fmod(0.5 * (absx - m), absy)
        r = m - 2.0 * half
    return math.copysign(1.0, x) * r


@numba.njit(cache=True, nogil=True, inline="always")
def _wrap_angle(angle: float) -> float:  # pragma: no cover - compiled
    """:func:`~hqp_caging.interfaces.geometry.wrap_angle` of a finite angle [rad]."""
    wrapped = _py_remainder(angle, _TWO_PI)
    return math.pi if wrapped == -math.pi else wrapped


@numba.njit(cache=True, nogil=True, inline="always")
def _norm_scaled(a: float, b: float, mx: float) -> float:  # pragma: no cover - compiled
    """CPython 3.11 ``vector_norm`` of (a, b) >= 0 with the largest ``mx`` normal, > 0."""
    max_e = math.frexp(mx)[1]
    scale = math.ldexp(1.0, -max_e)
    csum = 1.0
    frac1 = 0.0
    frac2 = 0.0
    frac3 = 0.0
    for i in range(2):
        x = (a if i == 0 else b) * scale
        t = x * _T27
        hi = t - (t - x)
        lo = x - hi
        x = hi * hi
        oldcsum = csum
        csum += x
        frac1 += (oldcsum - csum) + x
        x = 2.0 * hi * lo
        oldcsum = csum
        csum += x
        frac2 += (oldcsum - csum) + x
        frac3 += lo * lo
    h = math.sqrt(csum - 1.0 + (frac1 + frac2 + frac3))
    x = h
    t = x * _T27
    hi = t - (t - x)
    lo = x - hi
    x = -hi * hi
    oldcsum = csum
    csum += x
    frac1 += (oldcsum - csum) + x
    x = -2.0 * hi * lo
    oldcsum = csum
    csum += x
    frac2 += (oldcsum - csum) + x
    x = -lo * lo
    oldcsum = csum
    csum += x
    frac3 += (oldcsum - csum) + x
    x = csum - 1.0 + (frac1 + frac2 + frac3)
    return (h + x / (2.0 * h)) / scale


@numba.njit(cache=True, nogil=True)
def py_hypot(x: float, y: float) -> float:  # pragma: no cover - compiled
    """CPython 3.11's ``math.hypot(x, y)`` (``math.dist(p, q)`` is that of ``p - q``)."""
    a = abs(x)
    b = abs(y)
    mx = 0.0
    if a > mx:
        mx = a
    if b > mx:
        mx = b
    if math.isinf(mx):
        return mx
    if math.isnan(a) or math.isnan(b):
        return math.nan
    if mx == 0.0:
        return mx
    if math.frexp(mx)[1] < -1023:  # subnormal: divided by the largest instead of scaled
        csum = 1.0
        frac = 0.0
        for i in range(2):
            x = (a if i == 0 else b) / mx
            x = x * x
            oldcsum = csum
            csum += x
            frac += (oldcsum - csum) + x
        return mx * math.sqrt(csum - 1.0 + frac)
    return _norm_scaled(a, b, mx)


@numba.njit(cache=True, nogil=True, inline="always")
def _point(
    data: np.ndarray, at: int, s: float
) -> tuple[float, float]:  # pragma: no cover - compiled
    """:meth:`Segment.point` at local arc length ``s`` [m] of the segment at ``data[at:]``."""
    x0 = data[at]
    y0 = data[at + 1]
    c0 = data[at + 6]
    s0 = data[at + 7]
    if data[at + 5] != 0.0:
        return (x0 + s * c0, y0 + s * s0)
    k = data[at + 3]
    h = data[at + 2] + k * s
    return (x0 + (math.sin(h) - s0) / k, y0 - (math.cos(h) - c0) / k)


@numba.njit(cache=True, nogil=True, inline="always")
def _arc_closest(
    data: np.ndarray, at: int, qx: float, qy: float, lo: float, hi: float
) -> float:  # pragma: no cover - compiled
    """:meth:`Segment.closest` of an arc: its local arc length [m] in [lo, hi] closest to q."""
    lo = _py_max(lo, 0.0)
    hi = _py_min(hi, data[at + 4])
    cx = data[at + 8]
    cy = data[at + 9]
    rho = data[at + 10]
    a0 = data[at + 11]
    lap = data[at + 12]
    first = lo  # cands = [lo, hi], or [s_circle, lo, hi]
    second = hi
    third = math.nan
    ncand = 2
    if py_hypot(qx - cx, qy - cy) > 1e-12:
        sign = 1.0 if data[at + 3] > 0.0 else -1.0
        aq = math.atan2(qy - cy, qx - cx)
        s_circle = _py_mod(sign * (aq - a0), 2.0 * math.pi) * rho
        if s_circle < lo:
            s_circle += math.ceil((lo - s_circle) / lap) * lap
        if s_circle <= hi:
            first, second, third = s_circle, lo, hi
            ncand = 3
    best = first
    px, py = _point(data, at, best)
    best_d = py_hypot(px - qx, py - qy)
    for i in range(1, ncand):
        c = second if i == 1 else third
        px, py = _point(data, at, c)
        d = py_hypot(px - qx, py - qy)
        if d < best_d - 1e-12:
            best = c
            best_d = d
    return best


@numba.njit(cache=True, nogil=True, inline="always")
def _speed(
    to_go: float,
    curvature: float,
    cruise: float,
    arrival: float,
    slowdown: float,
    boat_speed: float,
    half_width: float,
) -> float:  # pragma: no cover - compiled
    """:meth:`SpeedProfile.speed` [m/s] with ``to_go`` [m] left, on ``curvature`` [1/m]."""
    if to_go <= 0.0:
        u = arrival
    elif to_go >= slowdown:
        u = cruise
    else:
        u = arrival + (cruise - arrival) * to_go / slowdown
    cap = boat_speed / (1.0 + abs(curvature) * half_width)
    return _py_max(_py_min(u, cap), _py_min(arrival, u))


@numba.njit(cache=True, nogil=True, inline="always")
def _locate(data: np.ndarray, s: float) -> tuple[int, float]:  # pragma: no cover - compiled
    """:meth:`Path.locate`: (segment index, local arc length [m]) of arc length ``s`` (clamped)."""
    n = int(data[0])
    starts = HEAD_WORDS
    s = _py_min(_py_max(s, 0.0), data[1])
    if not s >= 0.0:  # NaN: the first segment
        return 0, s - data[starts]
    # bisect.bisect_right(starts, s, 0, n) - 1
    lo = 0
    hi = n
    while lo < hi:
        mid = (lo + hi) // 2
        if s < data[starts + mid]:
            hi = mid
        else:
            lo = mid + 1
    k = lo - 1
    return k, s - data[starts + k]


@numba.njit(cache=True, nogil=True, inline="always")
def _path_point(data: np.ndarray, s: float) -> tuple[float, float]:  # pragma: no cover - compiled
    """:meth:`Path.point` at arc length ``s`` [m] (clamped)."""
    k, u = _locate(data, s)
    return _point(data, HEAD_WORDS + int(data[0]) + 1 + SEGMENT_WORDS * k, u)


@numba.njit(cache=True, nogil=True)
def virtual_kernel(
    data: np.ndarray,
    s_prev: float,
    t_prev: float,
    t: float,
    closest_s: float,
    max_lead: float,
    cruise: float,
    arrival: float,
    slowdown: float,
    boat_speed: float,
    half_width: float,
) -> tuple[float, float, float]:  # pragma: no cover - compiled
    """:meth:`~hqp_caging.guidance.los.VirtualTarget.update` after its first call.

    The target's arc length ``s_prev`` [m] at ``t_prev`` [s] advanced to ``t`` [s]
    (not earlier: the caller checks) and kept within ``max_lead`` [m] ahead of
    ``closest_s`` [m]; returns (s [m], its point x, y [m] on the path extended
    straight past its ends: :func:`~hqp_caging.guidance.los.point_at`).
    """
    length = data[1]
    segs = HEAD_WORDS + int(data[0]) + 1
    if s_prev >= 0.0 and s_prev <= length:  # Path.curvature(s_prev)
        ahead = data[segs + SEGMENT_WORDS * _locate(data, s_prev)[0] + 3]
    else:
        ahead = 0.0
    speed = _speed(length - s_prev, ahead, cruise, arrival, slowdown, boat_speed, half_width)
    s = s_prev + speed * (t - t_prev)
    s = _py_min(_py_max(s, closest_s), closest_s + max_lead)
    if s >= 0.0 and s <= length:
        x, y = _path_point(data, s)
        return s, x, y
    end = 0.0 if s < 0.0 else length
    x, y = _path_point(data, end)
    k, u = _locate(data, end)  # Path.tangent(end): the wrapped heading's cosine and sine
    at = segs + SEGMENT_WORDS * k
    h = _wrap_angle(data[at + 2] + data[at + 3] * u)
    return s, x + (s - end) * math.cos(h), y + (s - end) * math.sin(h)


@numba.njit(cache=True, nogil=True)
def los_kernel(
    data: np.ndarray,
    qx: float,
    qy: float,
    s_min: float,
    s_max: float,
    delta: float,
    cruise: float,
    arrival: float,
    slowdown: float,
    boat_speed: float,
    half_width: float,
) -> tuple[
    float,
    float,
    float,
    float,
    float,
    float,
    float,
    float,
    float,
    float,
    float,
    float,
    float,
    float,
    float,
    float,
]:  # pragma: no cover - compiled
    """:func:`~hqp_caging.guidance.los.los_reference`'s numbers (module doc).

    ``q`` [m] finite, the window [s_min, s_max] [m] not empty on the path,
    ``delta`` [m] > 0 (the caller checks); the speed profile's fields
    [m/s, m/s, m, m/s, m].
    """
    n = int(data[0])
    length = data[1]
    starts = HEAD_WORDS
    segs = HEAD_WORDS + n + 1
    # Path.project_parts
    lo = _py_max(s_min, 0.0)
    hi = _py_min(s_max, length)
    # bisect.bisect_left(starts, lo, 1, n + 1) - 1
    a_lo = 1
    a_hi = n + 1
    while a_lo < a_hi:
        mid = (a_lo + a_hi) // 2
        if data[starts + mid] < lo:
            a_lo = mid + 1
        else:
            a_hi = mid
    k = a_lo - 1
    best_d = math.nan
    best_s = math.nan
    best_k = -1
    while k < n:
        a = data[starts + k]
        if a > hi:
            break
        at = segs + SEGMENT_WORDS * k
        if data[at + 5] != 0.0:
            sx = data[at]
            sy = data[at + 1]
            c0 = data[at + 6]
            s0 = data[at + 7]
            along = (qx - sx) * c0 + (qy - sy) * s0
            u = _py_min(_py_max(along, _py_max(lo - a, 0.0)), _py_min(hi - a, data[at + 4]))
            dist = py_hypot((sx + u * c0) - qx, (sy + u * s0) - qy)
        else:
            u = _arc_closest(data, at, qx, qy, lo - a, hi - a)
            px, py = _point(data, at, u)
            dist = py_hypot(px - qx, py - qy)
        if best_k < 0 or dist < best_d - 1e-12:
            best_d = dist
            best_s = a + u
            best_k = k
        k += 1
    s = best_s
    k = best_k
    at = segs + SEGMENT_WORDS * k
    u = s - data[starts + k]
    qpx, qpy = _point(data, at, u)
    curvature = data[at + 3]
    h = data[at + 2] + curvature * u
    dx = qx - qpx
    dy = qy - qpy
    sin_h = math.sin(h)
    cos_h = math.cos(h)
    e = -dx * sin_h + dy * cos_h
    along = dx * cos_h + dy * sin_h
    inside = (s > 1e-9 and s < length - 1e-9) or length == 0.0
    if inside or (s <= 1e-9 and along > 0.0) or (s >= length - 1e-9 and along < 0.0):
        along = 0.0
    # los_reference
    gamma = _wrap_angle(h)
    s_ext = s + along
    on_path = s_ext >= 0.0 and s_ext <= length
    kappa = curvature if on_path else 0.0
    tx = math.cos(gamma)
    ty = math.sin(gamma)
    px = qpx + along * tx
    py = qpy + along * ty
    to_go = length - s_ext
    u = _speed(to_go, kappa, cruise, arrival, slowdown, boat_speed, half_width)
    chi = gamma - math.atan2(e, delta)
    vx = u * math.cos(chi)
    vy = u * math.sin(chi)
    shrink = _py_max(1.0 - kappa * e, 0.1)
    turn = kappa * u * math.cos(chi - gamma) / shrink
    course_rate = turn + delta * u * e / (e * e + delta * delta) ** 1.5
    return (
        s_ext,
        px,
        py,
        vx,
        vy,
        gamma,
        turn,
        chi,
        course_rate,
        u,
        gamma,
        kappa,
        e,
        to_go,
        px + delta * tx,
        py + delta * ty,
    )


light_cache_load(los_kernel, virtual_kernel, py_hypot)
