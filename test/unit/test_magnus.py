# Copyright 2026 The yaw_predictor authors
# SPDX-License-Identifier: Apache-2.0
"""
Magnus: the paper's approximations against the exact root, and the sign convention.

1. Approximations (magnus.py) converge to the exact complex u = v + i w as
   z = rho^2 G^2 (T - D/2)^2 / (G^2/4 - rho M)^2 -> 0, at the order their expansion
   says: with D = 0 the terms the paper drops in Eq. 50 (k rho D/2, rho^2 D^2/4)
   vanish, so what remains is the expansion alone: Eq. 52 is exact (to rounding),
   Eqs. 55, 56, 57 are off by O(z) (Eq. 55 by z/4 + O(z^2)), Eq. 54 by O(z^3).
   With D != 0 the error is O(z) plus the dropped terms' relative size. The exact
   reference is mpmath's complex sqrt at 40 digits: wkb.complex_sqrt forms w as
   sqrt((|u^2| - Re u^2)/2), which cancels when |Im u^2| << Re u^2 and leaves w with
   an absolute error of about sqrt(eps) |u| (relative eps/z): harmless for the
   predictor (a growth error of 1e-8 per radian of phase) but it would hide the
   O(z) convergence below z ~ 1e-6.
2. Sign convention, against the numerical solution: the two fitted modes, each
   integrated on its own, grow and decay as the WKB amplitudes say (one grows, the
   other decays), for Magnus of both signs and for both senses of spin. Growth
   factors agree to 3 % (measured <= 0.2 % for a growing mode; a decaying mode is
   compared only until it has lost 30x against the other, see test_wkb_accuracy).
"""

import math

import mpmath as mp
import numpy as np
import pytest
from stone_cases import SPINNER, vehicle

from yaw_predictor.environment.atmosphere import ExponentialAtmosphere
from yaw_predictor.flight.trajectory import StraightPath
from yaw_predictor.theory import magnus, wkb
from yaw_predictor.theory.coefficients import sample_path
from yaw_predictor.theory.reference import solve_numerical

RHO, M, G, K = 0.05, -3.5e-4, 0.02, 1.5e-4


def _w_for(T, D=0.0, k=K):
    """Exact (v, w) at 40 digits: u^2 of Eq. 45 written out here, mpmath's sqrt."""
    with mp.workdps(40):
        re = (mp.mpf(G) ** 2 / 4 + RHO * (mp.mpf(k) * D / 2 - M)
              - (mp.mpf(RHO) * D) ** 2 / 4)
        im = -mp.mpf(RHO) * G * (mp.mpf(T) - mp.mpf(D) / 2)
        u = mp.sqrt(mp.mpc(re, im))
        return float(u.real), float(u.imag)


def test_approximations_converge_at_their_order():
    """D = 0: Eq. 52 exact, 55/56/57 O(z), 54 O(z^3) as z -> 0."""
    x0 = 0.25 * G * G - RHO * M
    zs, errs = [], {name: [] for name in ('52', '54', '55', '56', '57')}
    for T in np.geomspace(2e-2, 1e-5, 7):
        z = magnus.z_parameter(RHO, 0.0, M, T, G)
        v, w = _w_for(T)
        zs.append(z)
        errs['52'].append(abs(magnus.eq52_w2(RHO, 0.0, M, T, G) / w ** 2 - 1.0))
        errs['54'].append(abs(magnus.eq54_w2(RHO, 0.0, M, T, G) / w ** 2 - 1.0))
        errs['55'].append(abs(magnus.eq55_w2(RHO, 0.0, M, T, G) / w ** 2 - 1.0))
        errs['56'].append(abs(magnus.eq56_w(RHO, 0.0, M, T, G) / w - 1.0))
        errs['57'].append(abs(magnus.eq57_v(RHO, M, G) / v - 1.0))
        # Eq. 64: z = 4 w^2 / v^2 to first order; Eq. 48's sign: 2 v w = -G rho T.
        assert abs(z - 4.0 * w * w / (v * v)) <= 2.0 * z * z
        assert 2.0 * v * w == pytest.approx(-G * RHO * T, rel=1e-9)
        assert magnus.eq68_w(RHO, 0.0, M, T, G) == -magnus.eq56_w(RHO, 0.0, M, T, G)
        theta = magnus.eq69_theta(v, w)
        assert math.tan(theta) == pytest.approx(-w / v, rel=1e-12)
        # The library's exact_vw is that root, to 1e-7 of |u| (see below).
        vl, wl = magnus.exact_vw(RHO, K, 0.0, M, T, G)
        assert abs(vl - v) <= 1e-12 * v and abs(wl - w) <= 1e-7 * v
    zs = np.array(zs)
    assert zs[0] > 1e-2 and zs[-1] < 1e-7 and x0 > 0
    # Eq. 52 is exact; sqrt(1 + z) - 1 loses digits as eps / z (cancellation).
    assert np.all(np.array(errs['52']) <= 1e-15 / zs + 1e-12)
    e55 = np.array(errs['55'])
    np.testing.assert_allclose(e55[zs < 1e-3] / zs[zs < 1e-3], 0.25, rtol=0.01)
    for name in ('56', '57'):
        e = np.array(errs[name])
        assert np.all(e <= zs) and e[-1] < 1e-7          # O(z), and really -> 0
        slope = np.polyfit(np.log(zs[2:]), np.log(e[2:]), 1)[0]
        assert 0.9 < slope < 1.1, (name, slope)
    e54 = np.array(errs['54'])
    big = zs > 1e-4                                       # above rounding
    assert np.all(e54[big] <= zs[big] ** 3)


def test_dropped_terms_bound_the_error_with_damping():
    """D != 0: error of Eq. 55/57 <= z + (k rho D/2 + rho^2 D^2/4) / X0 (Eq. 50's drop)."""
    D = 2.9e-3
    x0 = 0.25 * G * G - RHO * M
    drop = (0.5 * K * RHO * D + 0.25 * (RHO * D) ** 2) / x0
    for T in (1e-2, 1e-3, D / 2 + 1e-4):
        z = magnus.z_parameter(RHO, D, M, T, G)
        v, w = _w_for(T, D)
        assert abs(magnus.eq55_w2(RHO, D, M, T, G) / w ** 2 - 1.0) <= z + 2.0 * drop
        assert abs(magnus.eq57_v(RHO, M, G) / v - 1.0) <= z + drop
        assert abs(magnus.eq56_w(RHO, D, M, T, G) / w - 1.0) <= z + 2.0 * drop
    # At T = D/2 there is no Magnus term at all: w = 0 exactly.
    assert _w_for(D / 2, D)[1] == 0.0


# Spin-stabilised body (short, high Ix/I), 10 Hz at 600 m/s: G-dominated motion.
CASES = {
    'T > D, spin +': (dict(CMp_alpha=6.0), 10.0, 'nutation'),
    'T > D, spin -': (dict(CMp_alpha=6.0), -10.0, 'nutation'),
    'T < 0, spin +': (dict(CMp_alpha=-2.0), 10.0, 'precession'),
    'T < 0, spin -': (dict(CMp_alpha=-2.0), -10.0, 'precession'),
}


@pytest.mark.parametrize('name', list(CASES))
def test_magnus_grows_one_mode_and_damps_the_other(name):
    """Each fitted mode integrated numerically grows/decays as WKB says."""
    extra, hz, growing = CASES[name]
    veh = vehicle(SPINNER, CN_alpha=3.0, CD=0.3, CM_alpha=-0.3, CMq=-20.0, **extra)
    atm = ExponentialAtmosphere(1.225, 6700.0, 300.0)
    path = StraightPath(15e3, 600.0, math.radians(80.0), 2.0 * math.pi * hz, 38e3)
    s = np.linspace(0.0, path.s_end, 3001)
    c = sample_path(path, veh, atm, s)
    par = veh.parameters(2.0, 2.0 * math.pi * hz, 600.0)
    D, Mv, T, Gv = (float(x) for x in (par.D, par.M, par.T, par.G))
    rho0, k = float(atm.density(15e3)), math.sin(math.radians(80.0)) / 6700.0

    def at(si):
        return rho0 * math.exp(-k * si), D, Mv, T, Gv

    r = wkb.evaluate(c, 0.02j, 0.0)
    # w has Eq. 48's sign on the branch sign(v) = sign(G): 2 v w = -G rho (T - D/2).
    np.testing.assert_allclose(2.0 * r.u.real * r.u.imag,
                               -c.G * c.density * (c.T - 0.5 * c.D), rtol=1e-6)
    amps = {'nutation': r.nutation_amp, 'precession': r.precession_amp}
    for i, mode in enumerate(('nutation', 'precession')):
        x = solve_numerical(s, at, *r.mode_start[i])[0]
        num = np.abs(x) / np.abs(x[0])
        pred = amps[mode] / amps[mode][0]
        other = amps['precession' if mode == 'nutation' else 'nutation']
        lost = (other / other[0]) / pred
        m = lost < 30.0
        assert np.count_nonzero(m) > 100
        np.testing.assert_allclose(num[m], pred[m], rtol=0.03)
        if mode == growing:
            assert num[-1] > 2.0 and pred[-1] > 2.0
            np.testing.assert_allclose(num, pred, rtol=0.03)
        else:
            assert pred[-1] < 0.5 and np.min(num[m]) < 0.7
    # Nutation is the fast mode turning with the spin: its rate has the sign of G.
    assert np.all(np.sign(r.nutation_rate) == np.sign(hz))
    assert np.all(np.abs(r.nutation_rate) > np.abs(r.precession_rate))


def test_root_on_the_negative_real_axis_ignores_the_sign_of_zero():
    # No spin and no Magnus moment: u^2 is real and may be negative (non-oscillatory).
    # The engines' arithmetic gives im = +0.0 or -0.0 there; the root must not follow
    # the zero's sign, or w flips at one sample and the mode integrals break (a 3 %
    # error at a coast's apogee, found by test_kernel_agreement's property test).
    from yaw_predictor.theory import kernels as K
    for im in (0.0, -0.0):
        v, w = K.complex_sqrt(-4.0, im)
        assert (v, w) == (0.0, 2.0)
        v, w = K.complex_sqrt(np.array([-4.0, 9.0]), np.array([im, im]))
        np.testing.assert_array_equal(w, [2.0, im])
    # Off the axis the principal root's sign still follows im.
    assert K.complex_sqrt(-4.0, -1e-300)[1] < 0.0
