# Copyright 2026 The yaw_predictor authors
# SPDX-License-Identifier: Apache-2.0
"""
Gravity's share of the damping: WKB with pg against the numerical solution (slow).

The embedded default coast, 4000 points, both modes integrated exactly: the WKB error
stays within the paper equation's bound where delta_max < 1e-2, and the term changes
the bound there. The rest of the checks: unit/test_gravity_damping.py.
"""

import numpy as np

from yaw_predictor.flight.case import default_case_path, load_case
from yaw_predictor.theory import wkb
from yaw_predictor.theory.coefficients import coefficient_function, sample_path
from yaw_predictor.theory.reference import solve_numerical


def test_wkb_with_gravity_follows_the_exact_solution_through_the_atmosphere():
    case = load_case(default_case_path())
    s = np.linspace(0.0, case.path.s_end, 4000)
    c = sample_path(case.path, case.vehicle, case.atmosphere, s, with_gravity=True)
    assert c.P_gravity is not None and np.all(c.P_gravity[:-1] < 0)   # 0 at apogee
    r = wkb.evaluate(c, case.xi0, case.dxi0_ds)
    at = coefficient_function(case.path, case.vehicle, case.atmosphere, with_gravity=True)
    xn, xp = (solve_numerical(s, at, *r.mode_start[i])[0] for i in (0, 1))
    scale = np.abs(xn) + np.abs(xp)
    err = np.abs(r.xi - (xn + xp)) / scale
    trusted = r.delta_max < 1e-2
    assert trusted.sum() > 1000
    # The same bound as the paper's equation (test_wkb_accuracy: 3 % below 1e-2).
    assert err[trusted].max() < 0.03
    # And the term matters on this coast where the theory is trusted: the bound at the
    # last row with delta_max < 1e-2 (51 km) is 17 % larger (measured).
    plain = wkb.evaluate(sample_path(case.path, case.vehicle, case.atmosphere, s),
                         case.xi0, case.dxi0_ds)
    j = np.flatnonzero(trusted)[-1]
    assert r.upper[j] > 1.1 * plain.upper[j]
