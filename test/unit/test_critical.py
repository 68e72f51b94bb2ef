# Copyright 2026 The yaw_predictor authors
# SPDX-License-Identifier: Apache-2.0
"""
Critical density (Eq. 36 non-rolling, Eq. 41 rolling) against the numerical envelope.

Set-up: constant coefficients, rho = rho0 exp(-k S) from 20 rho_22 down to rho_22/10,
single-mode start (the fitted WKB nutation mode's xi, xi' at S = 0, where |delta| is
1e-5 or less), so |xi| of the numerical solution is a smooth envelope; for the rolling
cases T = D/2, so that the complex spin term that Eq. 41 neglects is zero. Its
extremum is located by a least-squares quartic of ln|xi| over |ln(rho/rho_cr)| < 0.4
(many cycles, so the small residual wiggle of the other mode averages out).

Measured (relative density differences; a = M/(kD), f = -(G^2/4M)/rho_22):

    case                  delta_cr  num vs Eq36/41  num vs printed  num vs Eq22
    G=0, a=-800           1.6e-4    -1.0e-4         -1.1e-4         -2.6e-4
    G=0, a=-100           1.3e-3    -1.1e-3         -1.1e-3         -2.3e-3
    f=0.6, a=-1000        1.0e-4    +4.4e-4         -3.1e-4         (-0.6: G matters)
    f=0.8, a=-1000        7.5e-5    -2.9e-4         -2.3e-3         (-0.8)
    f=0.6, a=-100         9.9e-4    +3.7e-3         -3.7e-3         (-0.6)

Tolerance and its reason. The roots are the exact extremum of the WKB envelope
exp(-Int rho D/2) |F|^(-1/4) (checked to 1e-3, the fit's resolution; measured
<= 4e-4). The exact envelope differs from it by the next WKB order, a factor
|1 + delta|^(-1/4); near a flat extremum a slope error moves the extremum a lot, so the
residual is a few delta_cr, and up to 5 delta_cr in the flattest (rolling) cases. The
test asserts that the residual is explained by that term: |num/root - 1| <=
2 |rho_2/root - 1| + 5e-4, where rho_2 is the extremum of the corrected envelope,
and that it is below 0.5 % in all these cases.

Printed vs corrected. Non-rolling, the printed Eq. 36 root differs from the corrected
one only at second order in kD/M (1e-7 here), far below the O(delta_cr) residual of
either: not resolvable by any envelope, which the test checks instead of an ordering.
Rolling, the printed Eq. 41 root moves by O(kD/M) relative to the much smaller
rho_cr = rho_22 + G^2/(4M): resolvable where G^2/4|M| approaches rho_22 (f = 0.8:
printed 8x further from the numerical extremum than corrected; asserted: 3x). At
f = 0.6 the two roots differ by 7e-4, the size of the residual itself, and the printed
one happens to land closer (3.1e-4 against 4.4e-4): there the comparison says nothing.
"""

import math

import numpy as np
import pytest
from stone_cases import constant_closure, constant_coefficients, lsq_extremum

from yaw_predictor.environment.atmosphere import ExponentialAtmosphere
from yaw_predictor.theory import critical, wkb
from yaw_predictor.theory.reference import solve_numerical

K, D = 1.5e-4, 2.9e-3
RHO_22 = K / (2.0 * D)

# label -> (a = M/(kD), f = -(G^2/4M)/rho_22)
CASES = {
    'G=0, a=-800': (-800.0, 0.0),
    'G=0, a=-100': (-100.0, 0.0),
    'f=0.6, a=-1000': (-1000.0, 0.6),
    'f=0.8, a=-1000': (-1000.0, 0.8),
    'f=0.6, a=-100': (-100.0, 0.6),
}


def _run(label):
    a, f = CASES[label]
    M = a * K * D
    G = math.sqrt(f * RHO_22 * 4.0 * abs(M))
    T = 0.5 * D
    rho0 = 20.0 * RHO_22
    s = np.linspace(0.0, math.log(200.0) / K, 20001)
    c = constant_coefficients(s, rho0, K, D, M, T, G)
    r = wkb.evaluate(c, 0.01j, 0.0)
    x0, dx0 = r.mode_start[0]
    xi, _ = solve_numerical(s, constant_closure(rho0, K, D, M, T, G), x0, dx0)
    root = critical.physical_root(K, D, M, G, T)
    printed = critical.physical_root(K, D, M, G, T, printed=True)
    single = wkb.evaluate(c, x0, dx0)
    rho = c.density
    corrected_env = single.nutation_amp * np.abs(1.0 + single.delta) ** -0.25
    i = int(np.argmin(np.abs(rho - root)))
    return dict(M=M, G=G, T=T, root=root, printed=printed,
                num=lsq_extremum(s, rho, np.abs(xi), root, K),
                wkb=lsq_extremum(s, rho, single.nutation_amp, root, K),
                second=lsq_extremum(s, rho, corrected_env, root, K),
                delta_cr=float(np.abs(single.delta[i])), delta0=float(np.abs(r.delta[0])))


@pytest.fixture(scope='module')
def runs():
    return {label: _run(label) for label in CASES}


@pytest.mark.parametrize('label', list(CASES))
def test_root_is_the_extremum_of_the_numerical_envelope(runs, label):
    """Eq. 36/41 root vs the numerical envelope's extremum (tolerance: module doc)."""
    r = runs[label]
    assert r['delta0'] < 1e-4                       # a clean single-mode start
    assert abs(r['wkb'] / r['root'] - 1.0) < 1e-3   # the root is the WKB extremum
    miss = abs(r['num'] / r['root'] - 1.0)
    assert miss <= 2.0 * abs(r['second'] / r['root'] - 1.0) + 5e-4, r
    assert miss < 5e-3, r


def test_non_rolling_root_beats_eq22(runs):
    """Eq. 36 (with its small terms) is closer to the numerical extremum than Eq. 22."""
    for label in ('G=0, a=-800', 'G=0, a=-100'):
        r = runs[label]
        rho22 = critical.eq22(K, D)
        assert abs(r['num'] / r['root'] - 1.0) < 0.6 * abs(r['num'] / rho22 - 1.0)
        # Printed vs corrected: a second-order difference, unresolvable (module doc).
        assert abs(r['printed'] / r['root'] - 1.0) < 0.01 * r['delta_cr']


def test_rolling_printed_root_is_further_where_resolvable(runs):
    """Show the printed Eq. 41 root misses the extremum 3x more at f = 0.8 (8x seen)."""
    r = runs['f=0.8, a=-1000']
    assert abs(r['num'] / r['printed'] - 1.0) > 3.0 * abs(r['num'] / r['root'] - 1.0)
    assert abs(r['wkb'] / r['printed'] - 1.0) > 1e-3  # not the WKB envelope's extremum
    # The rolling root is well away from Eq. 22: G really matters in these cases.
    assert r['root'] < 0.3 * RHO_22


def test_roots_and_the_choice_of_the_physical_one():
    """Both roots of the quadratic, the physical choice, and 'none' cases."""
    M, G = -800.0 * K * D, 0.0
    r1, r2 = critical.roots(K, D, M, G)
    small, large = sorted([r1, r2])
    for rho in (small, large):                      # both really solve the quadratic
        a2, a1, a0 = critical.quadratic_coefficients(K, D, M, G)
        assert abs(a2 * rho * rho + a1 * rho + a0) < 1e-12 * abs(a1 * rho)
    assert abs(small / RHO_22 - 1.0) < 1e-3
    assert abs(large - (-4.0 * M / D ** 2)) < 0.01 * large    # 33 kg/m^3: not air
    assert critical.physical_root(K, D, M, G) == pytest.approx(small, rel=1e-12)
    assert math.isnan(critical.physical_root(K, D, M, G, rho_max=0.5 * small))
    # Rolling: G^2/(4M) lowers rho_cr; enough spin removes it altogether.
    g_half = math.sqrt(0.5 * RHO_22 * 4.0 * abs(M))
    assert critical.physical_root(K, D, M, g_half) == pytest.approx(
        RHO_22 + g_half ** 2 / (4.0 * M), rel=1e-2)
    assert math.isnan(critical.physical_root(K, D, M, 2.0 * math.sqrt(RHO_22 * 4.0 * abs(M))))
    # D < 0: no critical density in the air (k/2D < 0; the other root, -4M/D^2 =
    # 165 kg/m^3, lies beyond any rho_max and is refused by it).
    assert math.isnan(critical.physical_root(K, -D, M, 0.0, rho_max=1.3))
    # Vectorised over a grid of k.
    ks = np.array([1e-4, 1.5e-4, 2e-4])
    np.testing.assert_allclose(critical.physical_root(ks, D, M, 0.0), ks / (2 * D), rtol=2e-3)


def test_critical_altitude_from_the_density():
    """first_crossing + altitude_at_density: where the ascent meets rho_cr."""
    atm = ExponentialAtmosphere(1.225, 6700.0, 300.0)
    gamma = math.radians(80.0)
    s = np.linspace(0.0, 60000.0, 3001)
    h = 5000.0 + s * math.sin(gamma)
    rho = atm.density(h)
    rho_cr = np.full_like(s, 0.0259)
    s_cr, i = critical.first_crossing(s, rho, rho_cr)
    assert s[i] <= s_cr <= s[i + 1]
    h_cr = atm.altitude_at_density(0.0259)
    assert abs((5000.0 + s_cr * math.sin(gamma)) - h_cr) < 2.0   # m (linear interpolation)
    assert critical.first_crossing(s, rho, np.full_like(s, 10.0)) is None
