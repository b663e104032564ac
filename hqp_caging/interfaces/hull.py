"""QBoat-I hull parameters, derived from the published figures.

The paper gives four numbers for the OceanScience QBoat-I as used by USC RESL
(section V): length 2.1 m, beam 0.7 m, mass 48 kg with batteries, and a top
speed of 1.5 m/s (section VI). :class:`HullFigures` holds them together with
the few assumptions that textbook estimates need (block coefficient, windage
height, actuator geometry ...), each stated with its origin. :func:`derive_params`
turns them into the coefficients of the Fossen 3-DOF model
(:class:`VesselParams`); :func:`qboat_params` is the default hull.

Conventions: body frame x forward, y to port, z up (r > 0 turns the bow to
port, counter-clockwise seen from above); origin at the centre of gravity,
which is taken amidships on the centre line (x_g = y_g = 0). Hydrodynamic
derivatives are stored as positive magnitudes (``added_mass_surge = -X_udot``).

Derivation (numbers for the default figures, fresh water rho = 998 kg/m^3,
nu = 1.0e-6 m^2/s at 20 C; Echo Park Lake is a fresh-water lake):

1. Displacement and draft. nabla = m / rho = 0.0481 m^3. With a block
   coefficient C_B = 0.45 (small flat-bottomed planing-type hull), the draft is
   T = nabla / (C_B L B) = 0.073 m. Wetted surface (Denny-Mumford)
   S = 1.7 L T + nabla / T = 0.92 m^2.
2. Resistance and full thrust. R(U) = 1/2 rho S U^2 ((1 + k) C_F(Re) + C_R) with
   the ITTC-57 line C_F = 0.075 / (log10 Re - 2)^2 (C_F = 3.7e-3 at 1.5 m/s),
   form factor k = 0.2 and a residuary (wave) coefficient C_R = 5e-3: the hull
   is short and beamy (L/B = 3, L/nabla^(1/3) = 5.8) and runs at Froude number
   0.33, on the rising flank of the wave-resistance hump, where systematic
   series give C_R of a few 1e-3. R(1.5 m/s) = 9.8 N. The top speed is reached
   at full forward thrust, so the two thrusters give 9.8 N together, 4.9 N
   each.
3. Surge damping. X = -(X_u + X_|u|u |u_r|) u_r is fitted to R(U) by least squares
   on 0.1 ... 1.5 m/s under the constraint that it passes exactly through
   R(1.5) = full thrust: X_u = 0.44 N s/m, X_|u|u = 4.05 N s^2/m^2. So full
   symmetric thrust balances drag exactly at 1.5 m/s.
4. Inertia. Rigid-body yaw inertia of a uniform elliptic water plane of axes L
   and B: I_z = m (L^2 + B^2) / 16 = 14.7 kg m^2 (radius of gyration 0.26 L, the
   usual 0.25 L of small craft).
5. Added mass. Surge: Soeding's estimate -X_udot = 2.7 rho nabla^(5/3) / L^2 =
   3.9 kg (8 % of m). Sway and yaw: Clarke et al. (1983) slender-body (strip)
   regressions, -Y_vdot = pi (T/L)^2 (1 + 0.16 C_B B/T - 5.1 (B/L)^2) 1/2 rho L^3
   = 19.6 kg and -N_rdot = pi (T/L)^2 (1/12 + 0.017 C_B B/T - 0.33 B/L)
   1/2 rho L^5 = 3.6 kg m^2. The cross terms Y_rdot, N_vdot are neglected (fore-
   aft symmetric hull; B/T = 9.6 is outside Clarke's regression range and the
   regressions give values of the order of the fit error there).
6. Sway-yaw lift damping. Clarke's linear derivatives are proportional to the
   forward speed U: Y_v = -pi (T/L)^2 (1 + 0.4 C_B B/T) 1/2 rho L^2 U,
   Y_r = -pi (T/L)^2 (-1/2 + 2.2 B/L - 0.08 B/T) 1/2 rho L^3 U,
   N_v = -pi (T/L)^2 (1/2 + 2.4 T/L) 1/2 rho L^3 U,
   N_r = -pi (T/L)^2 (1/4 + 0.039 B/T - 0.56 B/L) 1/2 rho L^4 U. Captive-model
   derivatives already contain the ideal-fluid (Munk) terms that the model
   produces through C_A(nu_r), so they are removed to avoid counting them twice:
   N_v -> N_v - (Y_vdot - X_udot) U and Y_r -> Y_r - X_udot U. Per unit speed
   this gives d_vv = 22.6, d_vr = -13.2, d_rv = -5.6, d_rr = 16.0 (SI). The
   model multiplies them by (|u_r| + U_0): the |u_r| part is the lift (a
   quadratic term of D(nu_r)); U_0 = 0.1 m/s gives a small constant linear
   floor that stands for skin friction and radiation damping at rest, so the
   linearisation at rest stays asymptotically stable. The damping matrix
   stays positive definite (4 d_vv d_rr > (d_vr + d_rv)^2), and the hull is
   straight-line stable over 0 ... 1.5 m/s (eigenvalues of the linearised
   sway-yaw system all negative).
7. Cross-flow drag (strip theory). A section of draft T moving sideways has
   drag coefficient C_D = 0.69 (Hoerner's curve, flat for B/2T > 3.5), so
   Y_|v|v = 1/2 rho T C_D L = 52.6 N s^2/m^2 and, integrating (x r)|x r| x
   along the hull, N_|r|r = 1/2 rho T C_D L^4 / 32 = 15.2 N m s^2.
8. Thrusters. Two fixed thrusters at the transom (x = -0.95 m), 0.25 m either
   side of the centre line (B/2 - 0.1 m). Thrust follows the propeller law
   T = T_max n |n| in the normalised motor speed n in [-1, 1], with reverse
   thrust 60 % of forward (open propellers in reverse give 50-70 %). The motor
   speed follows its command with a first-order lag of 0.2 s (small DC motor
   and propeller). Yaw moment N = y_t (T_starboard - T_port); full differential
   thrust gives 1.95 N m.
9. Rudder. Area from the DNV rule A_R = T L / 100 (1 + 25 (B/L)^2) =
   5.8e-3 m^2, aspect ratio 2 (it reaches below the shallow hull), lift slope
   (Whicker-Fehlner) C_L_alpha = 1.8 pi AR / (sqrt(AR^2 + 4) + 1.8) = 2.44 /rad,
   at the transom x_r = -L/2. Lift 1/2 rho A_R C_L_alpha delta u_r |u_r| (grows
   with speed squared; 8.3 N at 30 deg and 1.5 m/s, a yaw moment of 8.7 N m,
   four times what differential thrust gives: the rudder is what makes
   high-speed turns possible), induced drag C_L^2 / (pi e AR) with e = 0.9.
   Limits: +-30 deg (stall of a low-aspect-ratio foil); the servo is a 0.1 s
   first-order lag with a 60 deg/s rate limit.
   delta > 0 turns the bow to port (r > 0).
10. Wind. Frontal and lateral windage areas B h and L h with h = 0.3 m of
    freeboard and instruments; coefficients c_x = 0.6, c_y = 0.9 (open boat)
    and c_n = 0.05 (moment weathervaning the bow into the wind), in the
    Isherwood-type form X = -1/2 rho_a c_x A_F u_w V_w,
    Y = -1/2 rho_a c_y A_L v_w V_w, N = rho_a c_n A_L L u_w v_w, with
    (u_w, v_w) the hull velocity relative to the air in the body frame.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

from hqp_caging.errors import ConfigError

__all__ = [
    "STERN_ATTACHMENT",
    "HullFigures",
    "VesselParams",
    "derive_params",
    "hull_resistance",
    "qboat_params",
]


#: Body point (x forward, y to port) [m] of the stern fitting that holds a rope
#: end: half the QBoat-I's 2.1 m length behind the hull origin, on the centre line.
STERN_ATTACHMENT: tuple[float, float] = (-1.05, 0.0)


def _check_positive(obj: object, names: tuple[str, ...], prefix: str) -> None:
    """Raise ConfigError for the first listed field that is not a finite number > 0."""
    for name in names:
        value = getattr(obj, name)
        if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0.0):
            raise ConfigError(f"{prefix}{name}", value, "must be a finite number > 0")


def _check_nonnegative(obj: object, names: tuple[str, ...], prefix: str) -> None:
    """Raise ConfigError for the first listed field that is not a finite number >= 0."""
    for name in names:
        value = getattr(obj, name)
        if not (isinstance(value, (int, float)) and math.isfinite(value) and value >= 0.0):
            raise ConfigError(f"{prefix}{name}", value, "must be a finite number >= 0")


def _check_finite(obj: object, prefix: str) -> None:
    """Raise ConfigError for the first field that is not a finite number."""
    for f in fields(obj):  # type: ignore[arg-type]
        value = getattr(obj, f.name)
        if not (isinstance(value, (int, float)) and math.isfinite(value)):
            raise ConfigError(f"{prefix}{f.name}", value, "must be a finite number")


@dataclass(frozen=True)
class HullFigures:
    """Published hull figures and the stated assumptions behind the model.

    Attributes:
        length: overall length L [m] (paper: 2.1).
        beam: beam B at the widest section [m] (paper: 0.7).
        mass: mass with instruments and batteries [kg] (paper: 48).
        top_speed: speed at full forward thrust in calm water [m/s] (paper: 1.5).
        rho_water: water density [kg/m^3] (fresh water, 20 C).
        nu_water: kinematic viscosity of water [m^2/s] (20 C).
        rho_air: air density [kg/m^3].
        block_coefficient: C_B, displacement / (L B T) [-] (assumed).
        form_factor: k of the ITTC-57 viscous resistance (1 + k) C_F [-] (assumed).
        residuary_coefficient: C_R, wave-making resistance coefficient [-] (assumed).
        crossflow_cd: 2-D cross-flow drag coefficient of a hull section [-] (Hoerner).
        linear_floor_speed: U_0, speed added to |u_r| in the lift damping [m/s].
        thruster_x: longitudinal position of the thrusters [m] (< 0: aft).
        thruster_offset: lateral distance of each thruster from the centre line [m].
        reverse_ratio: reverse thrust / forward thrust at full command [-].
        motor_time_constant: first-order lag of the motor speed [s].
        rudder_aspect_ratio: rudder span / chord [-].
        rudder_efficiency: Oswald factor e of the induced drag [-].
        rudder_max_angle_deg: rudder angle limit [deg].
        rudder_rate_deg_s: rudder rate limit [deg/s].
        rudder_time_constant: rudder servo time constant [s].
        windage_height: mean height of the hull and instruments above water [m].
        wind_cx: surge wind-force coefficient [-].
        wind_cy: sway wind-force coefficient [-].
        wind_cn: yaw wind-moment coefficient [-] (> 0: weathervaning).
    """

    length: float = 2.1
    beam: float = 0.7
    mass: float = 48.0
    top_speed: float = 1.5
    rho_water: float = 998.0
    nu_water: float = 1.0e-6
    rho_air: float = 1.204
    block_coefficient: float = 0.45
    form_factor: float = 0.2
    residuary_coefficient: float = 0.005
    crossflow_cd: float = 0.69
    linear_floor_speed: float = 0.1
    thruster_x: float = -0.95
    thruster_offset: float = 0.25
    reverse_ratio: float = 0.6
    motor_time_constant: float = 0.2
    rudder_aspect_ratio: float = 2.0
    rudder_efficiency: float = 0.9
    rudder_max_angle_deg: float = 30.0
    rudder_rate_deg_s: float = 60.0
    rudder_time_constant: float = 0.1
    windage_height: float = 0.3
    wind_cx: float = 0.6
    wind_cy: float = 0.9
    wind_cn: float = 0.05

    def __post_init__(self) -> None:
        _check_finite(self, "hull.")
        _check_positive(
            self,
            (
                "length",
                "beam",
                "mass",
                "top_speed",
                "rho_water",
                "nu_water",
                "rho_air",
                "block_coefficient",
                "crossflow_cd",
                "thruster_offset",
                "reverse_ratio",
                "motor_time_constant",
                "rudder_aspect_ratio",
                "rudder_efficiency",
                "rudder_max_angle_deg",
                "rudder_rate_deg_s",
                "rudder_time_constant",
                "windage_height",
            ),
            "hull.",
        )
        _check_nonnegative(
            self,
            ("form_factor", "residuary_coefficient", "linear_floor_speed", "wind_cx", "wind_cy"),
            "hull.",
        )
        if self.block_coefficient > 1.0:
            raise ConfigError("hull.block_coefficient", self.block_coefficient, "must be <= 1")
        if 2.0 * self.thruster_offset > self.beam:
            raise ConfigError("hull.thruster_offset", self.thruster_offset, "must be <= beam / 2")


@dataclass(frozen=True)
class VesselParams:
    """Coefficients of the Fossen 3-DOF model of one hull (SI units, magnitudes > 0).

    Model (body frame, nu = (u, v, r), nu_r = nu - nu_c)::

        M nu_dot + C_RB(nu) nu + C_A(nu_r) nu_r + D(nu_r) nu_r = tau + tau_wind + tau_ext
                                                                  + M_A nu_c_dot
        M = diag(m + a_u, m + a_v, I_z + a_r)
        D(nu_r) nu_r = [ (X_u + X_|u|u |u_r|) u_r,
                         (|u_r| + U_0)(d_vv v_r + d_vr r) + Y_|v|v |v_r| v_r,
                         (|u_r| + U_0)(d_rv v_r + d_rr r) + N_|r|r |r| r ]

    Attributes:
        mass: m [kg].
        inertia_z: I_z about the centre of gravity [kg m^2].
        added_mass_surge: a_u = -X_udot [kg].
        added_mass_sway: a_v = -Y_vdot [kg].
        added_inertia_yaw: a_r = -N_rdot [kg m^2].
        surge_linear: X_u, linear surge damping [N s/m].
        surge_quadratic: X_|u|u, quadratic surge damping [N s^2/m^2].
        lift_vv: d_vv, sway force per sway velocity per speed [N s^2/m^2].
        lift_vr: d_vr, sway force per yaw rate per speed [N s^2/rad/m] (may be < 0).
        lift_rv: d_rv, yaw moment per sway velocity per speed [N s^2/m] (may be < 0).
        lift_rr: d_rr, yaw moment per yaw rate per speed [N m s^2/(rad m)].
        linear_floor_speed: U_0 [m/s].
        sway_quadratic: Y_|v|v [N s^2/m^2].
        yaw_quadratic: N_|r|r [N m s^2/rad^2].
        thrust_forward: full forward thrust of one thruster [N].
        thrust_reverse: full reverse thrust of one thruster (magnitude) [N].
        thruster_x: longitudinal thruster position [m].
        thruster_offset: y_t, lateral offset of each thruster [m].
        motor_time_constant: motor-speed lag [s].
        rudder_x: x_r, longitudinal rudder position [m] (< 0: aft).
        rudder_area: A_R [m^2].
        rudder_lift_slope: C_L_alpha [1/rad].
        rudder_aspect_ratio: AR [-].
        rudder_efficiency: e [-].
        rudder_max_angle: angle limit [rad].
        rudder_rate: rate limit [rad/s].
        rudder_time_constant: servo time constant [s].
        wind_frontal_area: A_F [m^2].
        wind_lateral_area: A_L [m^2].
        wind_cx: [-].
        wind_cy: [-].
        wind_cn: [-].
        length: L, lever arm of the wind moment [m].
        rho_water: [kg/m^3].
        rho_air: [kg/m^3].
        top_speed: design top speed at full thrust [m/s].

    Raises:
        ConfigError: naming the field, for a non-finite value, a mass, inertia,
            area, limit or time constant that is not > 0, or a magnitude that
            is negative.
    """

    mass: float
    inertia_z: float
    added_mass_surge: float
    added_mass_sway: float
    added_inertia_yaw: float
    surge_linear: float
    surge_quadratic: float
    lift_vv: float
    lift_vr: float
    lift_rv: float
    lift_rr: float
    linear_floor_speed: float
    sway_quadratic: float
    yaw_quadratic: float
    thrust_forward: float
    thrust_reverse: float
    thruster_x: float
    thruster_offset: float
    motor_time_constant: float
    rudder_x: float
    rudder_area: float
    rudder_lift_slope: float
    rudder_aspect_ratio: float
    rudder_efficiency: float
    rudder_max_angle: float
    rudder_rate: float
    rudder_time_constant: float
    wind_frontal_area: float
    wind_lateral_area: float
    wind_cx: float
    wind_cy: float
    wind_cn: float
    length: float
    rho_water: float
    rho_air: float
    top_speed: float

    def __post_init__(self) -> None:
        _check_finite(self, "")
        _check_positive(
            self,
            (
                "mass",
                "inertia_z",
                "thrust_forward",
                "thrust_reverse",
                "thruster_offset",
                "motor_time_constant",
                "rudder_area",
                "rudder_lift_slope",
                "rudder_aspect_ratio",
                "rudder_efficiency",
                "rudder_max_angle",
                "rudder_rate",
                "rudder_time_constant",
                "length",
                "rho_water",
                "rho_air",
                "top_speed",
            ),
            "",
        )
        _check_nonnegative(
            self,
            (
                "added_mass_surge",
                "added_mass_sway",
                "added_inertia_yaw",
                "surge_linear",
                "surge_quadratic",
                "lift_vv",
                "lift_rr",
                "linear_floor_speed",
                "sway_quadratic",
                "yaw_quadratic",
                "wind_frontal_area",
                "wind_lateral_area",
                "wind_cx",
                "wind_cy",
            ),
            "",
        )
        if self.rudder_max_angle >= 0.5 * math.pi:
            raise ConfigError("rudder_max_angle", self.rudder_max_angle, "must be < pi/2 [rad]")

    @property
    def m11(self) -> float:
        """Surge entry of M, m + a_u [kg]."""
        return self.mass + self.added_mass_surge

    @property
    def m22(self) -> float:
        """Sway entry of M, m + a_v [kg]."""
        return self.mass + self.added_mass_sway

    @property
    def m33(self) -> float:
        """Yaw entry of M, I_z + a_r [kg m^2]."""
        return self.inertia_z + self.added_inertia_yaw

    @property
    def rudder_lift_gain(self) -> float:
        """k_delta = 1/2 rho A_R C_L_alpha, lift per angle per speed squared [N s^2/(rad m^2)]."""
        return 0.5 * self.rho_water * self.rudder_area * self.rudder_lift_slope

    @property
    def max_yaw_moment_thrusters(self) -> float:
        """Largest differential-thrust yaw moment, y_t (T_fwd + T_rev) [N m]."""
        return self.thruster_offset * (self.thrust_forward + self.thrust_reverse)

    def surge_drag(self, u_r: float) -> float:
        """Calm-water surge drag (X_u + X_|u|u |u_r|) u_r at water speed ``u_r`` [m/s] -> [N]."""
        return (self.surge_linear + self.surge_quadratic * abs(u_r)) * u_r


def hull_resistance(figures: HullFigures, speed: float) -> float:
    """Calm-water resistance 1/2 rho S U^2 ((1 + k) C_F + C_R) of the hull [N].

    Args:
        figures: hull figures.
        speed: forward speed U [m/s], >= 0.

    Returns:
        The resistance [N]; 0 at U = 0. C_F is the ITTC-57 line, evaluated at
        Re >= 1e4 to stay on the turbulent branch.
    """
    if speed <= 0.0:
        return 0.0
    volume = figures.mass / figures.rho_water
    draft = volume / (figures.block_coefficient * figures.length * figures.beam)
    wetted = 1.7 * figures.length * draft + volume / draft
    reynolds = max(speed * figures.length / figures.nu_water, 1.0e4)
    c_f = 0.075 / (math.log10(reynolds) - 2.0) ** 2
    c_t = (1.0 + figures.form_factor) * c_f + figures.residuary_coefficient
    return 0.5 * figures.rho_water * wetted * speed * speed * c_t


def _fit_surge_damping(figures: HullFigures, full_thrust: float) -> tuple[float, float]:
    """Least-squares X_u, X_|u|u on 0.1 ... U_max with X_u U_max + X_|u|u U_max^2 = full thrust."""
    u_max = figures.top_speed
    num = 0.0
    den = 0.0
    for i in range(29):
        u = 0.1 + (u_max - 0.1) * i / 28.0
        g = u - u * u / u_max
        residual = hull_resistance(figures, u) - full_thrust * u * u / (u_max * u_max)
        num += g * residual
        den += g * g
    x_u = max(num / den, 0.0)
    x_uu = (full_thrust - x_u * u_max) / (u_max * u_max)
    return x_u, x_uu


def derive_params(figures: HullFigures | None = None) -> VesselParams:
    """Derive every model coefficient from the hull figures (see the module docstring).

    Args:
        figures: hull figures and assumptions; ``HullFigures()`` (QBoat-I) if None.

    Returns:
        The validated :class:`VesselParams`.
    """
    fig = HullFigures() if figures is None else figures
    rho = fig.rho_water
    length, beam, mass = fig.length, fig.beam, fig.mass
    volume = mass / rho
    draft = volume / (fig.block_coefficient * length * beam)
    b_t = beam / draft
    b_l = beam / length
    t_l = draft / length
    slender = math.pi * t_l * t_l
    cb = fig.block_coefficient

    # 2-3. resistance, thrust, surge damping
    full_thrust = hull_resistance(fig, fig.top_speed)
    x_u, x_uu = _fit_surge_damping(fig, full_thrust)

    # 4-5. inertia and added mass
    inertia_z = mass * (length**2 + beam**2) / 16.0
    a_u = 2.7 * rho * volume ** (5.0 / 3.0) / length**2
    a_v = slender * (1.0 + 0.16 * cb * b_t - 5.1 * b_l * b_l) * 0.5 * rho * length**3
    a_r = slender * (1.0 / 12.0 + 0.017 * cb * b_t - 0.33 * b_l) * 0.5 * rho * length**5

    # 6. lift damping per unit speed (Clarke), Munk terms removed
    y_v = -slender * (1.0 + 0.4 * cb * b_t) * 0.5 * rho * length**2
    y_r = -slender * (-0.5 + 2.2 * b_l - 0.08 * b_t) * 0.5 * rho * length**3
    n_v = -slender * (0.5 + 2.4 * t_l) * 0.5 * rho * length**3
    n_r = -slender * (0.25 + 0.039 * b_t - 0.56 * b_l) * 0.5 * rho * length**4
    n_v_damp = n_v - (-a_v + a_u)  # N_v - (Y_vdot - X_udot), per unit speed
    y_r_damp = y_r + a_u  # Y_r - X_udot, per unit speed

    # 7. cross-flow drag
    y_vv = 0.5 * rho * draft * fig.crossflow_cd * length
    n_rr = 0.5 * rho * draft * fig.crossflow_cd * length**4 / 32.0

    # 9. rudder
    rudder_area = draft * length / 100.0 * (1.0 + 25.0 * b_l * b_l)
    ar = fig.rudder_aspect_ratio
    lift_slope = 1.8 * math.pi * ar / (math.sqrt(ar * ar + 4.0) + 1.8)

    # 10. wind
    h = fig.windage_height
    return VesselParams(
        mass=mass,
        inertia_z=inertia_z,
        added_mass_surge=a_u,
        added_mass_sway=a_v,
        added_inertia_yaw=a_r,
        surge_linear=x_u,
        surge_quadratic=x_uu,
        lift_vv=-y_v,
        lift_vr=-y_r_damp,
        lift_rv=-n_v_damp,
        lift_rr=-n_r,
        linear_floor_speed=fig.linear_floor_speed,
        sway_quadratic=y_vv,
        yaw_quadratic=n_rr,
        thrust_forward=0.5 * full_thrust,
        thrust_reverse=0.5 * full_thrust * fig.reverse_ratio,
        thruster_x=fig.thruster_x,
        thruster_offset=fig.thruster_offset,
        motor_time_constant=fig.motor_time_constant,
        rudder_x=-0.5 * length,
        rudder_area=rudder_area,
        rudder_lift_slope=lift_slope,
        rudder_aspect_ratio=ar,
        rudder_efficiency=fig.rudder_efficiency,
        rudder_max_angle=math.radians(fig.rudder_max_angle_deg),
        rudder_rate=math.radians(fig.rudder_rate_deg_s),
        rudder_time_constant=fig.rudder_time_constant,
        wind_frontal_area=beam * h,
        wind_lateral_area=length * h,
        wind_cx=fig.wind_cx,
        wind_cy=fig.wind_cy,
        wind_cn=fig.wind_cn,
        length=length,
        rho_water=rho,
        rho_air=fig.rho_air,
        top_speed=fig.top_speed,
    )


def qboat_params() -> VesselParams:
    """Model coefficients of the QBoat-I hull of the paper (``derive_params(HullFigures())``)."""
    return derive_params(HullFigures())
