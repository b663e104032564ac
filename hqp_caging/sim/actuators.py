"""Thrusters and rudder: command -> state -> force, with exact time evolution.

Thrusters. Each motor's normalised speed n in [-1, 1] follows its command c
with a first-order lag, n(t0 + s) = c + (n(t0) - c) exp(-s / tau_m); thrust
follows the propeller law T = T_fwd n |n| for n >= 0 and T = T_rev n |n| for
n < 0 (weaker in reverse), so a command saturates at +-1 and the thrust at
T_fwd forward, T_rev backward [N].

Rudder. The servo is a first-order lag with a rate limit,
delta_dot = clip((delta_c - delta) / tau_delta, -rate, rate), toward its
command (already clipped to +-delta_max): it slews at the rate limit while
|delta_c - delta| > rate tau_delta, then approaches exponentially (the two
phases join with the same slope). delta > 0 turns the bow to port (r > 0).

Both evolutions are exact for a command held over a step, so the integrator
evaluates the actuators at its stage times in closed form rather than
integrating them (no stiffness from the lags). A servo with a rate limit
only would have a corner inside almost every control period (it reaches
small command changes within a fraction of a step), which costs the
integrator its order; the first-order phase removes the corner.
"""

from __future__ import annotations

import math

from hqp_caging.interfaces.actuation import STOP, ActuatorCommand

__all__ = [
    "STOP",
    "ActuatorCommand",
    "motor_command_for_thrust",
    "motor_speed_after",
    "rudder_angle_after",
    "thrust_from_motor",
]


def thrust_from_motor(n: float, thrust_forward: float, thrust_reverse: float) -> float:
    """Thrust of one thruster at normalised motor speed ``n`` [-] -> [N].

    Args:
        n: motor speed in [-1, 1] (values outside are not clipped here).
        thrust_forward: thrust at n = 1 [N].
        thrust_reverse: thrust magnitude at n = -1 [N].
    """
    return (thrust_forward if n >= 0.0 else thrust_reverse) * n * abs(n)


def motor_command_for_thrust(thrust: float, thrust_forward: float, thrust_reverse: float) -> float:
    """Steady-state inverse of :func:`thrust_from_motor`, clipped to [-1, 1].

    Args:
        thrust: wanted thrust [N], > 0 forward.
        thrust_forward: thrust at n = 1 [N].
        thrust_reverse: thrust magnitude at n = -1 [N].

    Returns:
        The normalised motor command [-].
    """
    if thrust >= 0.0:
        return min(math.sqrt(thrust / thrust_forward), 1.0)
    return -min(math.sqrt(-thrust / thrust_reverse), 1.0)


def motor_speed_after(n0: float, command: float, decay: float) -> float:
    """Motor speed after a time s under a held command, first-order lag.

    Args:
        n0: motor speed at the start [-].
        command: held command [-].
        decay: exp(-s / tau_m) [-].
    """
    return command + (n0 - command) * decay


def rudder_angle_after(
    delta0: float, command: float, rate: float, time_constant: float, elapsed: float
) -> float:
    """Rudder angle after ``elapsed`` [s] under a held command (rate-limited first-order servo).

    Args:
        delta0: angle at the start [rad].
        command: held command [rad].
        rate: rate limit [rad/s].
        time_constant: servo time constant tau_delta [s].
        elapsed: time since the start [s], >= 0.
    """
    err = command - delta0
    band = rate * time_constant
    if err > band or err < -band:
        sign = 1.0 if err > 0.0 else -1.0
        t_slew = (abs(err) - band) / rate
        if elapsed <= t_slew:
            return delta0 + sign * rate * elapsed
        elapsed -= t_slew
        err = sign * band
    return command - err * math.exp(-elapsed / time_constant)
