# Copyright 2026 The yaw_predictor authors
# SPDX-License-Identifier: Apache-2.0
"""
Attitude quaternions to the complex yaw xi = beta + i alpha in a non-rolling frame.

Pure numpy (no RocketPy): the RocketPy converter and the tests share it.

Conventions (RocketPy's, checked against its source):
- inertial frame ENU (x east, y north, z up); body frame right-handed with e3 along
  the axis towards the nose; the quaternion q = (e0, e1, e2, e3), scalar first,
  rotates body components into inertial ones: v_inertial = K(q) v_body with
  K[0, 2] = 2 (e1 e3 + e0 e2) and so on (Matrix.transformation).
- RocketPy integrates q without renormalising, so |q| drifts from 1; K(q) is only a
  rotation for a unit quaternion. Every function here normalises q first.

The non-rolling frame (n1, n2, e3) shares the body axis e3 but has no angular velocity
component along it, so the body turns relative to it by the roll angle
Phi(t) = Int omega3 dt (omega3 = body roll rate, right-handed about e3). With
e1 = cos(Phi) n1 + sin(Phi) n2 and e2 = -sin(Phi) n1 + cos(Phi) n2, a vector with body
components (w1, w2) has non-rolling components w1' + i w2' = (w1 + i w2) exp(i Phi).

xi is the direction of the vehicle's velocity relative to the air, seen from the body:
|xi| = arccos(v . e3 / |v|) is the total angle of attack (frame independent) and
arg(xi) the direction of the lateral velocity components in (n1, n2). This is the
convention of Murphy's and McCoy's linear theory, xi = (v + i w) / V in a non-rolling
frame with x = y cross z forward, in which Eq. 3 has the gyroscopic term -i G xi' with
G > 0 for a positive (right-handed) roll rate, so that the fast (nutation) mode turns
the same way as the spin. A constant rotation of (n1, n2) (the choice of Phi(0)) or an
overall sign of xi only changes the mode amplitudes K0, K1, not the motion's form.
"""

import numpy as np

from yaw_predictor.theory.quadrature import cumulative_integral


def normalise_quaternions(q):
    """Return q / |q| along the last axis (shape (..., 4)); a zero quaternion is refused."""
    q = np.asarray(q, dtype=float)
    norm = np.linalg.norm(q, axis=-1, keepdims=True)
    if np.any(norm <= 0) or not np.all(np.isfinite(norm)):
        raise ValueError('attitude quaternion of zero or non-finite norm')
    return q / norm


def body_to_inertial(q):
    """Rotation matrices K (..., 3, 3), body -> inertial, of the normalised quaternions q."""
    e0, e1, e2, e3 = np.moveaxis(normalise_quaternions(q), -1, 0)
    k = np.empty(np.shape(e0) + (3, 3))
    k[..., 0, 0] = 1 - 2 * (e2 * e2 + e3 * e3)
    k[..., 0, 1] = 2 * (e1 * e2 - e0 * e3)
    k[..., 0, 2] = 2 * (e1 * e3 + e0 * e2)
    k[..., 1, 0] = 2 * (e1 * e2 + e0 * e3)
    k[..., 1, 1] = 1 - 2 * (e1 * e1 + e3 * e3)
    k[..., 1, 2] = 2 * (e2 * e3 - e0 * e1)
    k[..., 2, 0] = 2 * (e1 * e3 - e0 * e2)
    k[..., 2, 1] = 2 * (e2 * e3 + e0 * e1)
    k[..., 2, 2] = 1 - 2 * (e1 * e1 + e2 * e2)
    return k


def quaternion_from_matrix(k):
    """Return the unit quaternion (e0, e1, e2, e3), e0 >= 0, of a body -> inertial matrix."""
    k = np.asarray(k, dtype=float)
    tr = np.trace(k)
    # Shepperd's method: divide by the largest of the four candidate components.
    cand = np.array([1 + tr, 1 + 2 * k[0, 0] - tr, 1 + 2 * k[1, 1] - tr,
                     1 + 2 * k[2, 2] - tr])
    i = int(np.argmax(cand))
    r = 0.5 * np.sqrt(cand[i])
    if i == 0:
        q = [r, (k[2, 1] - k[1, 2]) / (4 * r), (k[0, 2] - k[2, 0]) / (4 * r),
             (k[1, 0] - k[0, 1]) / (4 * r)]
    elif i == 1:
        q = [(k[2, 1] - k[1, 2]) / (4 * r), r, (k[0, 1] + k[1, 0]) / (4 * r),
             (k[0, 2] + k[2, 0]) / (4 * r)]
    elif i == 2:
        q = [(k[0, 2] - k[2, 0]) / (4 * r), (k[0, 1] + k[1, 0]) / (4 * r), r,
             (k[1, 2] + k[2, 1]) / (4 * r)]
    else:
        q = [(k[1, 0] - k[0, 1]) / (4 * r), (k[0, 2] + k[2, 0]) / (4 * r),
             (k[1, 2] + k[2, 1]) / (4 * r), r]
    q = np.array(q)
    return q if q[0] >= 0 else -q


def attitude_along(direction, roll=0.0):
    """
    Quaternion of a body whose axis e3 points along `direction` (inertial, any length).

    e1 is the horizontal unit vector direction x up (turned by `roll` rad about e3), so
    e2 lies in the vertical plane of the direction; direction must not be vertical-exact
    when roll matters (a vertical axis takes e1 = east).
    """
    d = np.asarray(direction, dtype=float)
    e3 = d / np.linalg.norm(d)
    h = np.cross(e3, [0.0, 0.0, 1.0])
    e1 = h / np.linalg.norm(h) if np.linalg.norm(h) > 1e-12 else np.array([1.0, 0.0, 0.0])
    e2 = np.cross(e3, e1)
    c, s = np.cos(roll), np.sin(roll)
    e1, e2 = c * e1 + s * e2, -s * e1 + c * e2
    return quaternion_from_matrix(np.column_stack([e1, e2, e3]))


def total_angle_of_attack(q, v_air):
    """
    Angle between the body axis e3 and the air-relative velocity v_air (rad).

    q (n, 4) quaternions (normalised here), v_air (n, 3) inertial velocity of the vehicle
    relative to the air. Uses atan2(|v x e3|, v . e3), accurate at small angles.
    """
    k = body_to_inertial(q)
    e3 = k[..., :, 2]
    v = np.asarray(v_air, dtype=float)
    cross = np.linalg.norm(np.cross(v, e3), axis=-1)
    return np.arctan2(cross, np.sum(v * e3, axis=-1))


def nonrolling_yaw(t, q, omega3, v_air, phi0=0.0):
    """
    Complex yaw xi = beta + i alpha (rad) in the non-rolling frame (module docstring).

    t (n,) s, q (n, 4) attitude quaternions, omega3 (n,) body roll rate (rad/s), v_air
    (n, 3) inertial velocity relative to the air (m/s). The roll angle Phi = phi0 +
    Int omega3 dt is accumulated with a fourth-order rule on the given samples, so the
    samples must resolve the roll rate's variation (not the spin itself). Returns
    (xi, phi): xi with |xi| the total angle of attack, phi the roll angle (rad).
    """
    t = np.asarray(t, dtype=float)
    k = body_to_inertial(q)
    v = np.asarray(v_air, dtype=float)
    # Body components: K^T v.
    vb = np.einsum('...ji,...j->...i', k, v)
    lateral = vb[..., 0] + 1j * vb[..., 1]
    delta = np.arctan2(np.abs(lateral), vb[..., 2])
    phi = phi0 + cumulative_integral(np.asarray(omega3, dtype=float), t)
    mod = np.abs(lateral)
    unit = np.where(mod > 0, lateral / np.where(mod > 0, mod, 1.0), 1.0)
    return delta * unit * np.exp(1j * phi), phi
