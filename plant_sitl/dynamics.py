"""Rigid-body quadrotor of the paper (Eqs. 1-4) with motors, ground, drag and a slung load.

Model (NED inertial frame, FRD body frame, g = 9.81 m/s² along +z NED):

* Translation is integrated with the inertial velocity: ``p_dot = v_ned``,
  ``m v_ned_dot = R(q) (-T e3 + F_drag,body) + m g e3 + F_cable``. With ``v = R^T v_ned`` this is
  exactly Eqs. 1-2 (``v_dot = -[w×] v - T/m e3 + R^T g e3`` plus the external forces); the NED
  form keeps the cable and ground simple. ``v_body`` and ``v_dot_body`` are reported.
* Attitude: ``q_dot = 1/2 q ⊗ [w, 0]`` (Eq. 3, Hamilton, scalar last, body rates) and
  ``J w_dot = -w × J w + tau`` (Eq. 4), J diagonal. q is renormalised after every step.
* Motors: the command is allocated with the inverse of Eq. 64 (plus the mixer bias), each motor
  set-point clipped to ``[0, T_i,max]``; each thrust follows its set-point with a first-order lag
  ``T_i_dot = (T_i,cmd - T_i) / tau_m``. With a ``motor_model`` (``plant_sitl.motors``: the
  firmware's thrust-curve compensation and the motors' true curve; plant-sitl sets one) the
  clipped set-point is the thrust that curve gives for it. The lag is solved exactly over the
  step and evaluated at the RK4 stage times, so RK4 integrates the body with the true thrust
  history.
* Fixed-step classic RK4 at ``physics_hz`` (1 kHz default); the command is held over each step.
* Ground (z = 0): the vehicle starts at rest on it. While on the ground it is held level and
  still; it lifts off in the first step whose end-of-step net force points up. When z would pass
  0 going down it lands: z = 0, v = 0, w = 0, attitude levelled keeping its yaw. z never exceeds 0.
* Drag (``Perturbations(drag=True)``): ``F_body = -d v_body - c |v_body| v_body`` per axis
  (coefficients from the vehicle file), on the velocity relative to the air: still unless
  ``Perturbations`` gives a wind or a gust (``plant_sitl.perturbations``; the air's velocity is
  taken at each step's middle).
* Thrust loss (``Perturbations.thrust_loss``): from its start every motor gives that fraction
  less than it is driven to (thrust and torques alike).
* Centre-of-mass offset (``Perturbations.com_offset_m``, in the rotor plane): the thrust acts
  off the centre of mass and turns the body by T (y, -x, 0). ``motor_lag_scale`` and
  ``cable_length_scale`` scale the vehicle file's motor time constant and cable length.
* Slung load: a point mass on an elastic cable fixed at the centre of mass, so it pulls on the
  vehicle (no torque). The cable pulls only when stretched beyond its length:
  ``tension = k (L - l_p) + c L_dot`` while positive. The load has ground contact (it cannot go
  below z = 0; resting on the ground it feels Coulomb friction, linear below a small speed). It
  starts at rest on the ground at the take-off point with the cable slack, so it lifts once the
  vehicle climbs past the cable length; a vehicle started in the air has it hanging at rest
  straight below (or on the ground if that is closer). A rigid-rod pendulum was not chosen
  because it cannot rest on the ground at take-off. ``Perturbations(load_ground_contact=False)``
  removes the load's ground, as a pendulum model without ground would: the load then starts
  hanging at rest below the vehicle even when that is under z = 0, and the vehicle on the ground
  needs T > (m + m_p) g to lift off. The paper's figure-8 comes down to 0.80 m altitude, so with a
  1 m cable and ground contact the load touches the ground near the lowest point of each lap
  (the paper's experiments raised the path by 30 cm for that reason).

The steps themselves are compiled (``plant_sitl.rigid_body``); the class keeps the state, the
commands, the ground and the read-out.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from plant_sitl import rigid_body as rb
from plant_sitl.mixer import unmix_floats
from plant_sitl.motors import MotorModel
from plant_sitl.perturbations import NO_PERTURBATIONS, Perturbations, finite_values
from plant_sitl.rotation import quat_from_yaw, quat_normalize, yaw_from_quat
from plant_sitl.vehicle_model import GRAVITY_M_S2, VehicleModel

PAPER_INERTIA_SCALES = (0.7, 1.3)
"""The paper's inertia cases, J_true = scale J (Sec. 5.1.1, ±30 %)."""

PAPER_SLUNG_LOADS_KG = (0.021, 0.049, 0.050)
"""The paper's slung-load masses (Sec. 5.1.1 and 5.2), 1 m cable."""

PAPER_MIXER_BIAS_N = (0.06, 0.0, -0.03, 0.0)
"""A constant error on the motor allocation (paper Sec. 5.1: "Eq. 64 ... biased by some
constant"; no value is given). 5 % and 2.5 % of one motor's hover thrust (1.23 N) on motors 1
and 3: +0.03 N collective and about +0.011, -0.011 and +0.0001 N·m of roll, pitch, yaw torque."""


@dataclass(frozen=True)
class TruthState:
    """The simulated vehicle's exact state and derivatives at time ``t_s``."""

    t_s: float
    p_ned: np.ndarray
    v_ned: np.ndarray
    v_body: np.ndarray
    q: np.ndarray  # scalar last [x, y, z, w], body FRD -> NED
    w_body: np.ndarray
    v_dot_body: np.ndarray
    w_dot_body: np.ndarray
    specific_force_body: np.ndarray  # non-gravitational force / m, body FRD
    motor_thrust_n: np.ndarray
    on_ground: bool
    load_p_ned: np.ndarray | None
    load_v_ned: np.ndarray | None = None


class Quadrotor:
    """The simulated quadrotor: set a command, advance time, read the truth.

    Frames and units are docs/conventions.md's: position and velocity in local NED (m, m/s, z down,
    the ground at z = 0), attitude as a scalar-last quaternion ``[x, y, z, w]`` rotating body
    FRD to NED, body rates in rad/s, thrust in N along -z body, torques in N·m about body FRD.

    Parameters
    ----------
    vehicle : plant_sitl.vehicle_model.VehicleModel
        The truth vehicle (mass, inertia, arm length, drag coefficient, motor limits and lag,
        drag and slung-load tables).
    perturbations : Perturbations
        Differences from the vehicle file (inertia and mass scales, mixer bias, slung load,
        drag); none by default.
    physics_hz : float
        Fixed RK4 step rate in Hz (> 0).
    p0_ned : sequence of 3 float
        Initial position, NED, m; z = 0 starts at rest on the ground, z < 0 in the air.
    yaw0_rad : float
        Initial heading, rad (ignored when ``q0`` is given).
    v0_ned : sequence of 3 float, keyword-only
        Initial velocity, NED, m/s (zero on the ground).
    w0_body : sequence of 3 float, keyword-only
        Initial body rates, FRD, rad/s (zero on the ground).
    q0 : sequence of 4 float or None, keyword-only
        Initial attitude, scalar last, body FRD to NED (normalised; yaw-only on the ground);
        overrides ``yaw0_rad``. ``v0_ned``, ``w0_body``, ``q0``, ``gravity_m_s2`` and the load's
        start exist for tests and special starts.
    gravity_m_s2 : float, keyword-only
        Gravity along +z NED, m/s² (>= 0).
    load_p0_ned : sequence of 3 float or None, keyword-only
        Initial slung-load position, NED, m (None: at rest below the vehicle or on the ground).
    load_v0_ned : sequence of 3 float, keyword-only
        Initial slung-load velocity, NED, m/s.

    Raises
    ------
    TypeError
        ``vehicle`` or ``perturbations`` of the wrong type.
    ValueError
        A non-finite or out-of-range start, or a slung load too light for the step.
    """

    def __init__(
        self,
        vehicle: VehicleModel,
        perturbations: Perturbations = NO_PERTURBATIONS,
        physics_hz: float = 1000.0,
        p0_ned: Sequence[float] = (0.0, 0.0, 0.0),
        yaw0_rad: float = 0.0,
        *,
        v0_ned: Sequence[float] = (0.0, 0.0, 0.0),
        w0_body: Sequence[float] = (0.0, 0.0, 0.0),
        q0: Sequence[float] | None = None,
        gravity_m_s2: float = GRAVITY_M_S2,
        load_p0_ned: Sequence[float] | None = None,
        load_v0_ned: Sequence[float] = (0.0, 0.0, 0.0),
    ) -> None:
        if not isinstance(vehicle, VehicleModel):
            raise TypeError(f"vehicle must be a VehicleModel, got {type(vehicle).__name__}")
        if not isinstance(perturbations, Perturbations):
            raise TypeError(
                f"perturbations must be a Perturbations, got {type(perturbations).__name__}"
            )
        physics_hz = float(physics_hz)
        if not (math.isfinite(physics_hz) and physics_hz > 0.0):
            raise ValueError(f"physics_hz must be finite and > 0, got {physics_hz}")
        gravity_m_s2 = float(gravity_m_s2)
        if not (math.isfinite(gravity_m_s2) and gravity_m_s2 >= 0.0):
            raise ValueError(f"gravity_m_s2 must be finite and >= 0, got {gravity_m_s2}")
        p0 = finite_values("p0_ned", p0_ned, 3)
        v0 = finite_values("v0_ned", v0_ned, 3)
        w0 = finite_values("w0_body", w0_body, 3)
        if p0[2] > 0.0:
            raise ValueError(f"p0_ned z = {p0[2]} is below the ground: give z <= 0 (NED, up is -z)")
        if q0 is None:
            yaw = float(yaw0_rad)
            if not math.isfinite(yaw):
                raise ValueError(f"yaw0_rad must be finite, got {yaw0_rad!r}")
            q = quat_from_yaw(yaw)
        else:
            q = quat_normalize(finite_values("q0", q0, 4))
        self.vehicle = vehicle
        self.perturbations = perturbations
        self.physics_hz = physics_hz
        self._h = 1.0 / physics_hz
        self._g = gravity_m_s2
        self._m = vehicle.mass_kg * perturbations.mass_scale
        jx, jy, jz = (perturbations.inertia_scale * j for j in vehicle.inertia_kg_m2)
        self._J = (jx, jy, jz)
        self._J_diff = (jy - jz, jz - jx, jx - jy)  # Eq. 4's gyroscopic coefficients
        self._inv_m = 1.0 / self._m
        self._l = vehicle.arm_length_m
        self._cd = vehicle.c_d_m
        self._tmax = vehicle.motor_thrust_max_n
        self._bias = perturbations.mixer_bias_n
        tau_m = vehicle.motor_time_constant_s * perturbations.motor_lag_scale
        self._lag_half = math.exp(-0.5 * self._h / tau_m) if tau_m > 0.0 else 0.0
        self._lag_full = self._lag_half * self._lag_half
        self._perturbations = perturbations
        self._windy = perturbations.windy
        self._drag_on = perturbations.drag or self._windy
        self._wind = np.array(perturbations.wind_at(0.0))
        self._lossy = perturbations.thrust_loss > 0.0
        self._efficiency = perturbations.thrust_efficiency_at(0.0)
        self._com_x, self._com_y = perturbations.com_offset_m
        self._d_lin = vehicle.drag.rotor_linear_n_s_m
        self._d_quad = vehicle.drag.body_quadratic_n_s2_m2

        self._on_ground = p0[2] == 0.0
        if self._on_ground:
            if any(v0) or any(w0):
                raise ValueError(
                    "a vehicle starting on the ground (p0_ned z = 0) starts at rest: "
                    "give zero v0_ned and w0_body, or start it in the air (z < 0)"
                )
            if abs(q[0]) > 1e-12 or abs(q[1]) > 1e-12:
                raise ValueError(
                    "a vehicle starting on the ground (p0_ned z = 0) is level: "
                    "give a yaw-only q0 or use yaw0_rad"
                )
        state = [*p0, *v0, *q.tolist(), *w0]

        self._mL = perturbations.slung_load_kg
        self._load_ground = perturbations.load_ground_contact
        if self._mL > 0.0:
            state += self._init_load(p0, load_p0_ned, load_v0_ned)
        self._state = np.array(state)
        self._params = self._kernel_params()
        self._motor = np.zeros(4)
        self._target = np.zeros(4)
        self._steps = 0
        self._t_requested_s = 0.0
        self.motor_model: MotorModel | None = None
        """The firmware's thrust curve compensation and the motors' true curve
        (``plant_sitl.motors``), applied to each motor's clipped set-point; None (the default,
        and what the in-process simulations fly): the motors give what they are asked."""

    def _init_load(
        self,
        p0: list[float],
        load_p0_ned: Sequence[float] | None,
        load_v0_ned: Sequence[float],
    ) -> list[float]:
        """The cable's constants; returns the load's initial position and velocity."""
        sl = self.vehicle.slung_load
        self._l0 = sl.cable_length_m * self.perturbations.cable_length_scale
        self._kc = sl.cable_stiffness_n_m
        self._cc = sl.cable_damping_n_s_m
        self._mu = sl.ground_friction
        self._v_eps = sl.ground_friction_speed_m_s
        omega_h = self._h * math.sqrt(self._kc / self._mL + self._mu * self._g / self._v_eps)
        if omega_h > 0.5:
            raise ValueError(
                f"slung load of {self._mL} kg is too light for the cable stiffness at "
                f"{self.physics_hz} Hz (step x natural rate = {omega_h:.2f} > 0.5): raise "
                "physics_hz or the load mass"
            )
        if load_p0_ned is None:
            hang_z = p0[2] + self._l0 + self._mL * self._g / self._kc
            lp = [p0[0], p0[1], min(hang_z, 0.0) if self._load_ground else hang_z]
        else:
            lp = finite_values("load_p0_ned", load_p0_ned, 3)
            if lp[2] > 0.0 and self._load_ground:
                raise ValueError(f"load_p0_ned z = {lp[2]} is below the ground: give z <= 0")
        return [*lp, *finite_values("load_v0_ned", load_v0_ned, 3)]

    def _kernel_params(self) -> np.ndarray:
        """The constants of ``plant_sitl.rigid_body``'s kernels, at its ``P_*`` indices."""
        c = np.zeros(rb.N_PARAMS)
        c[rb.P_H], c[rb.P_G], c[rb.P_INV_M] = self._h, self._g, self._inv_m
        c[rb.P_JX : rb.P_JZ + 1] = self._J
        c[rb.P_DYZ : rb.P_DXY + 1] = self._J_diff
        c[rb.P_ARM], c[rb.P_CD] = self._l, self._cd
        c[rb.P_LAG_HALF], c[rb.P_LAG_FULL] = self._lag_half, self._lag_full
        c[rb.P_COM_X], c[rb.P_COM_Y] = self._com_x, self._com_y
        c[rb.P_DRAG] = float(self._drag_on)
        c[rb.P_D_LIN : rb.P_D_LIN + 3] = self._d_lin
        c[rb.P_D_QUAD : rb.P_D_QUAD + 3] = self._d_quad
        c[rb.P_LOAD_KG] = self._mL
        if self._mL > 0.0:
            c[rb.P_CABLE_M], c[rb.P_CABLE_K], c[rb.P_CABLE_C] = self._l0, self._kc, self._cc
            c[rb.P_MU], c[rb.P_V_EPS] = self._mu, self._v_eps
        c[rb.P_LOAD_GROUND] = float(self._load_ground)
        return c

    # ----------------------------------------------------------------- commands
    def set_command(self, thrust_n: float, torque_nm: Sequence[float]) -> None:
        """Command collective thrust and body torque, held until the next command.

        Allocated to the motors by the inverse of Eq. 64 plus the mixer bias, each set-point
        clipped to ``[0, T_i,max]``; the motors follow with their lag.

        Parameters
        ----------
        thrust_n : float
            Collective thrust, N, along -z body (finite).
        torque_nm : sequence of 3 float
            Roll, pitch, yaw torque about body FRD x, y, z, N·m (finite).

        Raises
        ------
        ValueError
            A non-finite value.
        """
        tx, ty, tz = finite_values("torque_nm", torque_nm, 3)
        thrust_n = float(thrust_n)
        if not math.isfinite(thrust_n):
            raise ValueError(f"thrust_n must be finite, got {thrust_n}")
        motors = unmix_floats(thrust_n, tx, ty, tz, self._l, self._cd)
        b = self._bias
        self._set_targets([motors[0] + b[0], motors[1] + b[1], motors[2] + b[2], motors[3] + b[3]])

    def set_motor_targets(self, motor_thrust_n: Sequence[float]) -> None:
        """Command each motor's thrust directly (no mixer, no mixer bias).

        Parameters
        ----------
        motor_thrust_n : sequence of 4 float
            Thrust set-points of motors 1-4, N (finite), clipped to ``[0, T_i,max]``.

        Raises
        ------
        ValueError
            Not four finite numbers.
        """
        self._set_targets(finite_values("motor_thrust_n", motor_thrust_n, 4))

    def _set_targets(self, motors: list[float]) -> None:
        tmax = self._tmax
        clipped = [0.0 if t < 0.0 else tmax if t > tmax else t for t in motors]
        model = self.motor_model
        if model is not None and not model.linear:
            clipped = [tmax * model.thrust_fraction(t / tmax) for t in clipped]
        self._target = np.array(clipped)

    # ----------------------------------------------------------------- time
    @property
    def t_s(self) -> float:
        """Simulated time, s: a whole number of physics steps since the start."""
        return self._steps * self._h

    @property
    def motor_targets_n(self) -> np.ndarray:
        """The clipped motor set-points the motors are lagging toward.

        Returns
        -------
        numpy.ndarray, shape (4,)
            Thrust set-points of motors 1-4, N (after the mixer bias and clipping).
        """
        return np.array(self._target)

    def advance(self, duration_s: float) -> None:
        """Integrate ``duration_s`` seconds holding the current command.

        Time moves in whole steps: requested durations accumulate and the plant runs the steps
        that bring its clock nearest to the total requested so far, so durations that are not a
        multiple of the step neither drift nor get lost (a single tiny call may run 0 steps).

        Parameters
        ----------
        duration_s : float
            Simulated time to advance, s (finite, >= 0).

        Raises
        ------
        ValueError
            A negative or non-finite duration.
        """
        duration_s = float(duration_s)
        if not (math.isfinite(duration_s) and duration_s >= 0.0):
            raise ValueError(f"duration_s must be finite and >= 0, got {duration_s}")
        self._t_requested_s += duration_s
        n = round(self._t_requested_s * self.physics_hz) - self._steps
        while n > 0:
            wind, efficiency = self._air_and_motors(n)
            done, self._on_ground, touched = rb.rk4_steps(
                self._state, self._motor, self._target, n, self._on_ground, self._params,
                wind, efficiency,
            )  # fmt: skip
            self._steps += done
            n -= done
            if touched:
                self._touch_down(self._state)

    def _air_and_motors(self, n: int) -> tuple[np.ndarray, np.ndarray]:
        """The air's velocity (at each step's middle, NED) and the thrust efficiency for the
        next ``n`` steps, one row each; one row only when neither changes. The last step's are
        kept for ``truth``."""
        if self._windy or self._lossy:
            p, h = self._perturbations, self._h
            t = [(self._steps + i) * h for i in range(n)]
            wind = np.array([p.wind_at(ti + 0.5 * h) for ti in t])
            efficiency = np.array([p.thrust_efficiency_at(ti) for ti in t])
            self._wind, self._efficiency = wind[-1], float(efficiency[-1])
            return wind, efficiency
        return self._wind.reshape(1, 3), np.array([self._efficiency])

    def _touch_down(self, s: np.ndarray) -> None:
        """Landing: rest on z = 0, level, keeping the heading."""
        s[2] = 0.0
        s[3:6] = 0.0
        level = quat_from_yaw(yaw_from_quat(s[6:10].tolist()))
        if float(level @ s[6:10]) < 0.0:
            level = -level  # keep q continuous (same hemisphere as before)
        s[6:10] = level
        s[10:13] = 0.0
        self._on_ground = True

    # ----------------------------------------------------------------- output
    def _derivative_now(self) -> np.ndarray:
        """The state's time derivative now, under the motors' present thrust."""
        state = self._state
        contact = bool(self._mL > 0.0 and self._load_ground and state[15] >= 0.0)
        u, k = np.empty(4), np.empty(state.shape[0])
        rb.mix(self._motor, self._efficiency, self._params, u)
        rb.derivative(state, u, self._on_ground, contact, np.zeros_like(k), 0.0, self._params,
                      self._wind, k)  # fmt: skip
        return k

    def truth(self) -> TruthState:
        """The exact state now, with accelerations and the ideal accelerometer reading.

        Returns
        -------
        TruthState
            At ``t_s``: position (NED, m), velocity (NED and body FRD, m/s), attitude
            (scalar last, body FRD to NED), body rates (rad/s), body accelerations (m/s²,
            rad/s²), specific force (body FRD, m/s²), motor thrusts (N), ground contact and
            the slung load's position and velocity (NED; None without a load).
        """
        state = self._state
        load = self._mL > 0.0
        k = self._derivative_now()
        s = state.tolist()
        vx, vy, vz, qx, qy, qz, qw, wx, wy, wz = s[3:13]
        ax, ay, az = k[3:6].tolist()
        # R(q)^T, body FRD <- NED, row by row (the columns of R(q))
        r11 = 1.0 - 2.0 * (qy * qy + qz * qz)
        r21 = 2.0 * (qx * qy + qz * qw)
        r31 = 2.0 * (qx * qz - qy * qw)
        r12 = 2.0 * (qx * qy - qz * qw)
        r22 = 1.0 - 2.0 * (qx * qx + qz * qz)
        r32 = 2.0 * (qy * qz + qx * qw)
        r13 = 2.0 * (qx * qz + qy * qw)
        r23 = 2.0 * (qy * qz - qx * qw)
        r33 = 1.0 - 2.0 * (qx * qx + qy * qy)
        ux = r11 * vx + r21 * vy + r31 * vz  # v_body
        uy = r12 * vx + r22 * vy + r32 * vz
        uz = r13 * vx + r23 * vy + r33 * vz
        fz_ned = az - self._g  # specific force, NED: a_ned - g e3
        fx = r11 * ax + r21 * ay + r31 * fz_ned
        fy = r12 * ax + r22 * ay + r32 * fz_ned
        fz = r13 * ax + r23 * ay + r33 * fz_ned
        bx = r11 * ax + r21 * ay + r31 * az  # R^T a_ned
        by = r12 * ax + r22 * ay + r32 * az
        bz = r13 * ax + r23 * ay + r33 * az
        return TruthState(
            t_s=self.t_s,
            p_ned=np.array(s[0:3]),
            v_ned=np.array((vx, vy, vz)),
            v_body=np.array((ux, uy, uz)),
            q=np.array((qx, qy, qz, qw)),
            w_body=np.array((wx, wy, wz)),
            # Eq. 2: v_dot = R^T a_ned - w x v_body
            v_dot_body=np.array(
                (bx - (wy * uz - wz * uy), by - (wz * ux - wx * uz), bz - (wx * uy - wy * ux))
            ),
            w_dot_body=np.array(k[10:13]),
            specific_force_body=np.array((fx, fy, fz)),
            motor_thrust_n=np.array(self._motor),
            on_ground=self._on_ground,
            load_p_ned=np.array(s[13:16]) if load else None,
            load_v_ned=np.array(s[16:19]) if load else None,
        )
