# Copyright 2026 The yaw_predictor authors
# SPDX-License-Identifier: Apache-2.0
"""
The simulator's IMU: sensor_msgs/Imu readings of a simulated coast's true motion.

From the true yaw xi and its rate xi' (the numerical solution the simulator integrates)
along the case's path, in REP 103 body axes (x forward, y, z), by the kinematics of
docs/theory.md ("The motion from an IMU"):

    omega_b = -i V (xi' + rho L xi - i Omega) exp(-i Phi)   (omega.y + i omega.z)
    f_b     = -kappa xi exp(-i Phi)                          (f.y + i f.z)

with omega.x the path's roll rate p, Phi = roll_angle + Int p dt the body's roll in
the non-rolling frame whose n2 is the downward side of the trajectory plane,
f.x = -rho V^2 (A/2m) CD the drag, and white noise of the given densities (1-sigma per
sample density sqrt(rate)) plus a constant bias per axis. The case's
`simulation.imu` block sets them (`imu_config_from_mapping`).
"""

from dataclasses import dataclass, field
import math

import numpy as np

from yaw_predictor.errors import InputError
from yaw_predictor.flight.case import bounded_number, check_keys
from yaw_predictor.theory import kernels as K
from yaw_predictor.theory.coefficients import path_has_gravity
from yaw_predictor.theory.quadrature import cumulative_integral

IMU_KEYS = ('rate_hz', 'gyro_noise_density', 'accel_noise_density', 'gyro_bias',
            'accel_bias', 'roll_angle_deg')


@dataclass
class ImuSensorConfig:
    """The simulated IMU (SI units); rate_hz 0: none."""

    rate_hz: float = 0.0
    gyro_noise_density: float = 0.0      # rad/s/sqrt(Hz)
    accel_noise_density: float = 0.0     # m/s^2/sqrt(Hz)
    gyro_bias: tuple = field(default=(0.0, 0.0, 0.0))    # rad/s, body x, y, z
    accel_bias: tuple = field(default=(0.0, 0.0, 0.0))   # m/s^2
    roll_angle_deg: float = 0.0          # the body's roll at t = 0 (y from n1 towards n2)


def imu_config_from_mapping(data):
    """Validate the `simulation.imu` block (None: no IMU)."""
    if data is None:
        return ImuSensorConfig()
    check_keys('simulation.imu', data, IMU_KEYS)
    cfg = ImuSensorConfig()
    # Integer bounds: the messages print them as given ("in [0, 100000]").
    cfg.rate_hz = bounded_number('simulation.imu.rate_hz', data.get('rate_hz', 200.0),
                                 0, 100000)
    for key in ('gyro_noise_density', 'accel_noise_density'):
        setattr(cfg, key, bounded_number(f'simulation.imu.{key}', data.get(key, 0.0), 0, 1000))
    for key in ('gyro_bias', 'accel_bias'):
        v = data.get(key, [0.0, 0.0, 0.0])
        if not isinstance(v, (list, tuple)) or len(v) != 3:
            raise InputError(f'simulation.imu.{key}: expected [x, y, z] in body axes, '
                             f'got {v!r}')
        setattr(cfg, key, tuple(bounded_number(f'simulation.imu.{key}[{j}]', x, -1000, 1000)
                                for j, x in enumerate(v)))
    cfg.roll_angle_deg = bounded_number('simulation.imu.roll_angle_deg',
                                        data.get('roll_angle_deg', 0.0), -360, 360)
    return cfg


def path_terms(case, s):
    """
    Return (state, V, rho L, kappa, Omega, drag force per mass) along the path at s.

    rho L = rho (A/2m)(CN_alpha - CD), kappa = rho V^2 (A/2m) CN_alpha (m/s^2 per rad),
    Omega the path's turn rate (1/m; 0 on a path without gravity), the drag
    rho V^2 (A/2m) CD (m/s^2).
    """
    path, vehicle = case.path, case.vehicle
    st = path.state(s)
    rho, _, _, sound = case.atmosphere.at(st.altitude)
    mass_props, aero = vehicle.pack()
    cna, cd, _, _, _ = K.aero_at(st.speed / sound, aero)
    half = K.half_area_per_mass(mass_props)
    v = np.asarray(st.speed, float)
    cg = np.cos(st.gamma)
    omega = (K.path_turn_rate(K.gravity_turn(st.altitude, v, cg), st.altitude, cg)
             if path_has_gravity(path) else np.zeros_like(v))
    return (st, v, rho * K.eq4_lift(cna, cd, mass_props),
            K.normal_force_slope(rho, v, cna, mass_props),
            np.asarray(omega, float), rho * v * v * half * cd)


def imu_readings(case, t, s, xi, dxi, cfg, rng):
    """
    Return the Imu readings (n, 6) and the roll angle Phi (rad) at times t, distances s.

    Readings: angular_velocity x, y, z (rad/s) and linear_acceleration x, y, z (m/s^2),
    from the true yaw xi and its rate dxi (1/m) there (module docstring).
    """
    st, v, rho_l, kappa, omega, drag = path_terms(case, s)
    phi = math.radians(cfg.roll_angle_deg) + cumulative_integral(st.roll_rate, t)
    back = np.exp(-1j * phi)
    w = -1j * v * (dxi + rho_l * xi - 1j * omega) * back
    f = -kappa * xi * back
    out = np.stack([st.roll_rate * np.ones_like(v), w.real, w.imag, -drag, f.real, f.imag],
                   axis=1)
    out[:, :3] += cfg.gyro_bias
    out[:, 3:] += cfg.accel_bias
    root = math.sqrt(cfg.rate_hz)
    noise = rng.standard_normal(out.shape)
    out[:, :3] += cfg.gyro_noise_density * root * noise[:, :3]
    out[:, 3:] += cfg.accel_noise_density * root * noise[:, 3:]
    return out, phi
