# Copyright 2026 The yaw_predictor authors
# SPDX-License-Identifier: Apache-2.0
"""
The forced response to apogee against the numerical solution of the forced Eq. 3.

The default coast (3 Hz spin) and the same without spin, up to apogee: the WKB
variation of parameters where the modes hold, the RK4 fallback where they fail
(|delta| above the trust limit near the US76 layer changes high up, and the
non-oscillatory end of the spinless coast), flagged. docs/curvature.md.
"""

import numpy as np
import pytest
import yaml

from yaw_predictor.flight.case import case_from_mapping, default_case_path, sample_distances
from yaw_predictor.prediction.batch import predict
from yaw_predictor.theory import curvature, wkb
from yaw_predictor.theory.coefficients import coefficient_function, sample_path
from yaw_predictor.theory.reference import solve_numerical


@pytest.mark.parametrize('roll_rate0', [18.85, 0.0])
def test_forced_response_to_apogee(roll_rate0):
    data = yaml.safe_load(default_case_path().read_text())
    data['trajectory'].update(roll_rate0=roll_rate0)
    data['output'].update(points=600)
    data['theory'] = {'gravity_damping': True}
    case = case_from_mapping(data, default_case_path().parent)
    assert case.path.end_reason == 'apogee'
    s = sample_distances(case)
    c = sample_path(case.path, case.vehicle, case.atmosphere, s, with_gravity=True)
    r = wkb.evaluate(c, case.xi0, case.dxi0_ds, forcing=case.vehicle)
    fr = r.forced
    at = coefficient_function(case.path, case.vehicle, case.atmosphere, with_gravity=True)
    fa = curvature.forcing_function(case.path, case.vehicle, case.atmosphere)
    xf, _ = solve_numerical(s, at, 0j, 0j, forcing_at=fa, scale=1e-4, rtol=1e-9)
    beyond = s > 1000.0
    err = np.abs(fr.xi - xf)[beyond] / np.abs(xf)[beyond]
    # 2-3 % measured at 70-85 km where |delta| reaches 0.05-0.07 before the fallback.
    assert np.max(err) < 0.035
    assert fr.flag.any() and np.all(np.isfinite(fr.xi))
    if roll_rate0 == 0.0:
        assert not np.all(r.oscillatory)
        assert np.all(fr.flag[~r.oscillatory])
    cols, summary = predict(case)
    assert summary['forced_flagged_rows'] == int(fr.flag.sum())
    assert np.all(np.isfinite(cols['yaw_upper_rad']))
    assert np.all(cols['yaw_upper_rad'] >= cols['yaw_forced_rad'] - cols['yaw_upper_free_rad']
                  * (1 + 1e-12))
