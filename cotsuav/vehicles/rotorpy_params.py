"""Parameters of the ``rotorpy`` backend: a heavy-lift COTS quadrotor, in one place.

The airframe is an 8 kg X-quadrotor with a 0.9 m motor-to-motor diagonal and 21-inch
propellers (thrust-to-weight 2.6), the class of vehicle that carried 2 kg bricks at
MBZIRC. RotorPy's :class:`~rotorpy.vehicles.multirotor.Multirotor` needs the physical
coefficients as a ``quad_params`` dict; :meth:`RotorPyParams.quad_params` builds it, for the
nominal airframe or with a payload attached.

The stabilizer (see :mod:`cotsuav.vehicles.rotorpy_vehicle`) is RotorPy's ``cmd_vel``
controller -- a proportional velocity loop ``a = k_v (v_sp - v)``, an SE(3) attitude PD loop
``M = I (-kp_att e_R - kd_att w) + w x I w`` and the motor allocation, all computed with the
*nominal* mass and inertia -- preceded by the firmware's command shaping: saturation, an
integral trim and an acceleration (tilt) limit. The gains were chosen so that the paper's
method identifies time constants in the paper's family (x/y 0.5-0.9 s, z 0.2-0.4 s) and the
magnitude keeps close to -20 dB/decade up to 15 rad/s (attitude crossover at 33 rad/s).
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

GRAVITY = 9.81


def _axes(x: float, y: float, z: float) -> tuple[float, float, float]:
    return (float(x), float(y), float(z))


@dataclass(frozen=True)
class RotorPyParams:
    """Airframe, stabilizer and simulation settings of the ``rotorpy`` backend (SI units).

    Tuples are per world axis (x East, y North, z Up) unless said otherwise.
    """

    # -- airframe (physics) ---------------------------------------------------------------
    #: Take-off mass without payload (kg); the stabilizer always computes with this.
    mass_kg: float = 8.0
    #: Principal moments of inertia about the body axes (kg m^2).
    inertia_kg_m2: tuple[float, float, float] = _axes(0.22, 0.22, 0.40)
    #: Distance from the centre of mass to each rotor hub (m); rotors on the diagonals.
    arm_length_m: float = 0.45
    #: Rotor thrust coefficient (N / (rad/s)^2): about 19.6 N per rotor at 324 rad/s hover.
    k_eta: float = 1.87e-4
    #: Rotor drag-torque coefficient (N m / (rad/s)^2): 1.6 cm torque-to-thrust ratio.
    k_m: float = 3.0e-6
    #: Rotor (H-force) drag and induced-inflow coefficients (N / (rad/s) / (m/s)).
    k_d: float = 1.2e-3
    k_z: float = 1.2e-3
    #: Translational-lift coefficient (N / (m/s)^2 per rotor).
    k_h: float = 0.02
    #: Parasitic (quadratic) drag of the frame along the body axes (N / (m/s)^2).
    drag_coeff: tuple[float, float, float] = _axes(0.08, 0.08, 0.15)
    #: Motor first-order response time (s).
    motor_tau_s: float = 0.015
    #: Rotor speed limits (rad/s): idle and full throttle (thrust-to-weight 2.6).
    rotor_speed_min: float = 60.0
    rotor_speed_max: float = 520.0
    #: A payload hangs this far below the centre of mass (m), as a point mass.
    payload_offset_m: float = 0.25

    # -- stabilizer (what the maker tuned; opaque to the user) ----------------------------
    #: RotorPy's cmd_vel velocity gain k_v per axis (1/s): sets the dominant time constant
    #: (identified on the default campaign: 0.64 s x/y, 0.30 s z).
    k_v: tuple[float, float, float] = _axes(1.45, 1.45, 3.2)
    #: Integral trim gain per axis (1/s^2): removes steady errors from drag, wind, payload.
    k_i: tuple[float, float, float] = _axes(0.4, 0.4, 1.5)
    #: Largest acceleration the integral trim may ask for (m/s^2).
    trim_limit_mps2: float = 4.0
    #: RotorPy's attitude PD gains (1/s^2, 1/s): natural frequency 22 rad/s, damping 0.76.
    #: With the motor lag and the 100 Hz hold: about 30 deg phase margin at 33 rad/s, gain
    #: margin 4.6. Slower gains leave the x/y response of the fastest sines amplitude
    #: dependent (the thrust projection of a lagging attitude), failing the LTI check.
    kp_att: float = 500.0
    kd_att: float = 34.0
    #: Horizontal acceleration limit (m/s^2), about 39 degrees of tilt.
    max_horizontal_accel_mps2: float = 8.0
    #: Vertical acceleration limits (m/s^2): climb, and descent short of zero thrust.
    max_climb_accel_mps2: float = 9.0
    max_descent_accel_mps2: float = 0.9 * GRAVITY
    #: Command saturation (m/s).
    max_cmd_mps: tuple[float, float, float] = _axes(12.0, 12.0, 6.0)

    # -- simulation -------------------------------------------------------------------------
    #: Sample period of the interface (s): commands are taken and states returned at 50 Hz.
    dt: float = 0.02
    #: Stabilizer updates (and RK4 steps) per sample: 2 gives a 100 Hz inner loop.
    substeps: int = 2
    #: White measurement noise (standard deviations).
    vel_noise_mps: float = 0.02
    pos_noise_m: float = 0.005

    #: Documented response of the unladen vehicle: after a command step, 90 % of the final
    #: value within (s). Measured 1.4 s (x/y) and 0.6 s (z); a first-order lag reaches 90 % at
    #: 2.3 tau. With a 2 kg payload x/y take about 1.7 s.
    rise_90_s: tuple[float, float, float] = _axes(1.8, 1.8, 0.8)

    def with_noise(self, vel_noise_mps: float = 0.0, pos_noise_m: float = 0.0) -> RotorPyParams:
        """A copy with other measurement noise (zero by default: a quiet vehicle for tests)."""
        return replace(self, vel_noise_mps=vel_noise_mps, pos_noise_m=pos_noise_m)

    def hover_rotor_speed(self, payload_kg: float = 0.0) -> float:
        """Rotor speed (rad/s) that holds the airframe and ``payload_kg`` in hover."""
        return float(np.sqrt((self.mass_kg + payload_kg) * GRAVITY / (4 * self.k_eta)))

    def quad_params(self, payload_kg: float = 0.0) -> dict:
        """RotorPy's ``quad_params`` dict for the airframe carrying ``payload_kg``.

        The payload is a point mass ``payload_offset_m`` below the centre of mass. It moves
        the centre of mass down by ``d mp / (m0 + mp)`` (so the rotors sit that much above it)
        and adds ``d^2 m0 mp / (m0 + mp)`` to the roll and pitch inertia (parallel axes).
        """
        m0, mp, d = self.mass_kg, float(payload_kg), self.payload_offset_m
        m = m0 + mp
        shift = d * mp / m
        extra = d**2 * m0 * mp / m
        ixx, iyy, izz = self.inertia_kg_m2
        diag = self.arm_length_m / np.sqrt(2.0)
        rotor_xy = {"r1": (1, 1), "r2": (1, -1), "r3": (-1, -1), "r4": (-1, 1)}
        return {
            "mass": m,
            "Ixx": ixx + extra,
            "Iyy": iyy + extra,
            "Izz": izz,
            "Ixy": 0.0,
            "Ixz": 0.0,
            "Iyz": 0.0,
            "num_rotors": 4,
            "rotor_radius": 0.27,
            "rotor_pos": {
                k: np.array([sx * diag, sy * diag, shift]) for k, (sx, sy) in rotor_xy.items()
            },
            "rotor_directions": np.array([1, -1, 1, -1]),
            "rI": np.zeros(3),
            "c_Dx": self.drag_coeff[0],
            "c_Dy": self.drag_coeff[1],
            "c_Dz": self.drag_coeff[2],
            "k_eta": self.k_eta,
            "k_m": self.k_m,
            "k_d": self.k_d,
            "k_z": self.k_z,
            "k_h": self.k_h,
            "k_flap": 0.0,
            "tau_m": self.motor_tau_s,
            "rotor_speed_min": self.rotor_speed_min,
            "rotor_speed_max": self.rotor_speed_max,
            "motor_noise_std": 0.0,
            "k_w": 1.0,
            # RotorPy's cmd_vel multiplies the velocity error by k_v: an array works per axis.
            "k_v": np.asarray(self.k_v, dtype=float),
            "kp_att": self.kp_att,
            "kd_att": self.kd_att,
        }


#: The default heavy-lift vehicle.
DEFAULT_ROTORPY_PARAMS = RotorPyParams()
