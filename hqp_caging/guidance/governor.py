"""Reference governor: keep the formation's references within what the two boats can fly.

The merger treats the two boats as points whose velocities it chooses freely
within the speed bound. The references of the barycenter task (a velocity
v_b, the feed-forward plus the gain times the error) and of the orientation
task (a turn rate omega, the feed-forward plus the gain times the error) fix
three of the four components of the boats' velocities when the tasks are met:

    v_starboard = v_b + omega perp(d) / 2,   v_port = v_b - omega perp(d) / 2,

with d = p_starboard - p_port and perp(d) = (-d_y, d_x). When one of these
is longer than the speed bound the tasks cannot all be met; the merger then
solves the last (barycenter) level in the least-squares sense, and the
answer uses the freedom the tasks leave (the separation rate) to get a little
more barycenter velocity: the two boats' commanded courses part by tens of
degrees and change from tick to tick, the boats (which cannot move sideways)
turn after them, the low-level loop cuts the speed of a boat far off its
course, and the formation moves at a fraction of the commanded speed.

:func:`governor_scales` returns the factors that keep both implied boat
velocities within ``v_max``: the turn first (the orientation task is above
the barycenter's), the barycenter's velocity with what is left. The
supervisor scales the references with them (the feed-forward and the error
alike, so the task's answer scales), and the merger is asked only for what
it can give.
"""

from __future__ import annotations

import math

from hqp_caging.errors import require_positive

__all__ = ["governor_scales"]


def governor_scales(
    barycenter_velocity: tuple[float, float],
    turn_rate: float,
    d: tuple[float, float],
    v_max: float,
) -> tuple[float, float]:
    """Factors (alpha, beta) in [0, 1] so both boats stay within ``v_max`` [m/s].

    With the barycenter's velocity alpha v_b and the turn rate beta omega,
    |alpha v_b +- beta omega perp(d) / 2| <= v_max. beta < 1 only when the
    turn alone needs more than ``v_max`` (|omega| |d| / 2 > v_max); alpha is
    then 0. Otherwise beta = 1 and alpha is the largest factor <= 1 that
    fits.

    Args:
        barycenter_velocity: v_b [m/s] the barycenter task asks for.
        turn_rate: omega [rad/s] the orientation task asks for.
        d: p_starboard - p_port [m].
        v_max: the largest speed a boat is asked for [m/s], > 0.

    Raises:
        ConfigError: ``v_max`` is not positive.
    """
    v = (
        v_max
        if type(v_max) is float and 0.0 < v_max < math.inf
        else require_positive("governor.v_max", v_max)
    )
    half = 0.5 * turn_rate
    bx, by = -half * d[1], half * d[0]  # omega perp(d) / 2: the starboard boat's part
    b2 = bx * bx + by * by
    if b2 >= v * v:
        return 0.0, v / math.sqrt(b2)
    ax, ay = barycenter_velocity
    a2 = ax * ax + ay * ay
    if a2 == 0.0:
        return 1.0, 1.0
    alpha = 1.0
    for sign in (1.0, -1.0):
        # largest root of |alpha a + sign b|^2 = v^2 (the other is <= 0: |b| < v)
        ab = sign * (ax * bx + ay * by)
        root = (-ab + math.sqrt(ab * ab - a2 * (b2 - v * v))) / a2
        alpha = min(alpha, root)
    return max(alpha, 0.0), 1.0
