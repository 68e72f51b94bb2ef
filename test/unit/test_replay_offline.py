# Copyright 2026 The yaw_predictor authors
# SPDX-License-Identifier: Apache-2.0
"""
Offline re-prediction of simulated flights against their truth.

The truth is the simulator's yaw_measured: Eq. 3 integrated numerically along the
flown coast (reference.solve_numerical), an independent reference for the WKB bounds.
"""

import math

import numpy as np
import pytest

from yaw_predictor.analysis.replay import offline
from yaw_predictor.analysis.replay.offline import flight_metrics, predict_flight
from yaw_predictor.errors import InputError
from yaw_predictor.flight.case import default_case_path, load_case
from yaw_predictor.flight.simulation import simulate, simulation_config_from_mapping
from yaw_predictor.io.series import topic_statistics, TopicCounter, TopicSeries


@pytest.fixture(scope='module')
def case():
    return load_case(default_case_path())


@pytest.fixture(scope='module')
def clean_flight(case):
    return simulate(case)


def test_bounds_contain_truth_where_trusted(case, clean_flight):
    """
    Where wkb_delta_max <= 0.1 the exact motion stays inside the predicted bounds.

    Measured on the default case: coverage 0.999 there, and the upper bound within
    0.3 % of the measured peaks (median 1.0002). The thresholds discriminate: with
    CM_alpha off by -5 % / +5 % the same flight gave coverage 0.94 / 0.85 and ratio
    0.993 / 0.973, with the damping 5 % too strong 0.63 and 0.87.
    """
    pred = predict_flight(clean_flight.series, case.vehicle, case.atmosphere)
    m = flight_metrics(clean_flight.series, pred)
    assert m['coverage_trusted'] >= 0.99
    assert 1.0 <= m['upper_bound_ratio_median'] <= 1.02
    assert m['samples'] > 10000
    # The bounds' minimum sits at the critical altitude (Table 1: convergent below,
    # divergent above), to within the 2 km that the flat minimum allows.
    i = np.argmin(pred.upper)
    assert abs(pred.coefficients.altitude[i] - m['critical_altitude_m']) < 2000.0


def test_noisy_flight_with_dropouts_is_predicted(case):
    """Sensor noise, bias and dropouts degrade the fit only by the noise level."""
    cfg = simulation_config_from_mapping({
        'noise': {'altitude': 2.0, 'velocity': 0.2, 'roll_rate': 0.02, 'yaw_measured': 2e-6},
        'dropout': {'velocity': 0.05, 'roll_rate': 0.2, 'yaw_measured': 0.05},
        'seed': 7})
    flight = simulate(case, cfg)
    pred = predict_flight(flight.series, case.vehicle, case.atmosphere)
    m = flight_metrics(flight.series, pred)
    for arr in (pred.lower, pred.upper, pred.nutation_rate, pred.precession_rate,
                pred.result.delta_max):
        assert np.all(np.isfinite(arr))
    assert m['coverage_trusted'] >= 0.9
    assert 0.98 <= m['upper_bound_ratio_median'] <= 1.05
    # The same seed gives the same flight.
    again = simulate(case, cfg)
    assert np.array_equal(again.series['yaw_measured'].values,
                          flight.series['yaw_measured'].values)


def test_bad_samples_are_dropped_and_counted(case, clean_flight):
    series = dict(clean_flight.series)
    v = series['velocity']
    vals = v.values.copy()
    vals[10] = np.nan
    vals[20] = 0.0
    t = v.time.copy()
    t[30] = t[29] - 0.5   # out of order
    series['velocity'] = TopicSeries(time=t, values=vals)
    a = series['altitude']
    av = a.values.copy()
    av[5] = np.inf
    series['altitude'] = TopicSeries(time=a.time, values=av)
    pred = predict_flight(series, case.vehicle, case.atmosphere)
    assert pred.rejected['velocity'] == 3
    assert pred.rejected['altitude'] == 1
    assert np.all(np.isfinite(pred.upper))


def test_missing_topic_is_a_clear_error(case, clean_flight):
    series = {k: v for k, v in clean_flight.series.items() if k != 'roll_rate'}
    with pytest.raises(InputError, match='roll_rate'):
        predict_flight(series, case.vehicle, case.atmosphere)


def test_without_measurement_uses_initial_disturbance(case, clean_flight):
    """No yaw_measured: the configured disturbance at the first sample sets K0, K1."""
    series = {k: v for k, v in clean_flight.series.items() if k != 'yaw_measured'}
    pred = predict_flight(series, case.vehicle, case.atmosphere,
                          initial_yaw=complex(0.0, math.radians(2.0)))
    assert pred.fit['method'] == 'initial_disturbance'
    assert pred.upper[0] == pytest.approx(math.radians(2.0), rel=0.01)
    m = flight_metrics(series, pred)
    assert m['coverage'] is None and 'no yaw_measured' in m['note']


def test_local_peak_equals_brute_force():
    from yaw_predictor.analysis.replay.offline import local_peak
    rng = np.random.default_rng(1)
    t = np.sort(rng.random(2000)) * 100
    x = rng.random(2000)
    period = rng.random(2000) * 5 + 0.01
    lo = np.searchsorted(t, t - 0.5 * period, 'left')
    hi = np.searchsorted(t, t + 0.5 * period, 'right')
    ref = np.array([x[a:b].max() for a, b in zip(lo, hi)])
    np.testing.assert_array_equal(local_peak(t, x, period), ref)


def _thinned(flight, keep):
    """Return the flight's series with the samples kept where keep(key, t) is True."""
    out = {}
    for key, ser in flight.series.items():
        k = keep(key, ser.time)
        out[key] = TopicSeries(ser.time[k], ser.values[k])
    return out


def test_lost_samples_do_not_bias_the_fit(case, clean_flight):
    """
    Lost samples and a gap in the fit window leave the fitted amplitudes as they were.

    Most velocity samples and 0.3 s of everything are lost. The modes oscillate at
    about 1 Hz at the start: interpolated linearly across the gaps between velocity
    instants (0.3 s here) they come out about 90 % low. Evaluated at the measured yaw
    instants from the interpolated smooth path they agree to 0.5 %.
    """
    full = predict_flight(clean_flight.series, case.vehicle, case.atmosphere)
    t0 = clean_flight.series['yaw_measured'].time[0]
    rng = np.random.default_rng(3)

    def keep(key, t):
        k = np.ones(len(t), bool)
        if key == 'velocity':
            k = (np.arange(len(t)) % 30 == 0) | (t < t0 + 0.05)
        block = (t > t0 + 0.7) & (t < t0 + 1.0)      # 0.3 s of nothing at all
        return k & ~block & ((rng.random(len(t)) > 0.1) | (t == t0))
    lossy = _thinned(clean_flight, keep)
    pred = predict_flight(lossy, case.vehicle, case.atmosphere)
    for name in ('K0', 'K1'):
        a, b = complex(*full.fit[name]), complex(*pred.fit[name])
        assert abs(abs(b) / abs(a) - 1.0) < 5e-3, (name, a, b)
    ratio = np.interp(pred.time, full.time, full.upper) / pred.upper
    # Where the WKB is trusted: beyond (delta_max > 0.17 above 83 km), gravity's term
    # makes the bound there depend on how the thinned velocity is differenced.
    ratio = ratio[pred.result.delta_max <= offline.TRUSTED_DELTA]
    assert np.all(np.abs(ratio - 1.0) < 5e-3), (ratio.min(), ratio.max())
    # The gaps are found and named.
    gaps = pred.fit['gaps']
    assert set(gaps) == {'altitude', 'velocity', 'roll_rate', 'yaw_measured'}
    assert 0.3 <= gaps['yaw_measured']['largest_s'] < 0.35
    assert 'gaps in the fit window' in pred.fit['note']
    assert 'gaps' not in full.fit or not full.fit['gaps']
    m = flight_metrics(lossy, pred)
    assert m['coverage_trusted'] >= 0.99, m['coverage_trusted']


def test_metrics_count_received_expected_and_gaps(case):
    cfg = simulation_config_from_mapping({'dropout': {'roll_rate': 0.5}, 'seed': 4})
    flight = simulate(case, cfg)
    ser = dict(flight.series)
    v = ser['velocity']
    cut = (v.time > 10.0) & (v.time < 10.5)                # 0.5 s lost
    ser['velocity'] = TopicSeries(v.time[~cut], v.values[~cut])
    pred = predict_flight(ser, case.vehicle, case.atmosphere)
    topics = flight_metrics(ser, pred)['topics']
    duration = flight.duration_s
    for key, rate in cfg.rates_hz.items():
        st = topics[key]
        assert st['received'] == len(ser[key].time)
        assert abs(st['expected'] - duration * rate) <= 2, (key, st)
    assert abs(topics['roll_rate']['received'] / topics['roll_rate']['expected'] - 0.5) < 0.01
    assert abs(topics['velocity']['largest_gap_s'] - 0.51) < 0.011
    assert topics['altitude']['largest_gap_s'] == pytest.approx(1 / 20, rel=1e-6)


def test_topic_counter_agrees_with_topic_statistics():
    """The node's running count: received, expected from the stamps, the largest gap."""
    rng = np.random.default_rng(3)
    t = np.arange(0.0, 20.0, 0.01) + rng.normal(0.0, 2e-4, 2000)
    kept = np.concatenate([t[:700], t[711:1500:2], t[1500:]])   # a gap, then half lost
    counter = TopicCounter()
    for x in kept:
        counter.add(float(x))
    got, ref = counter.summary(), topic_statistics(kept)
    assert got['received'] == ref['received'] == len(kept)
    assert got['expected'] == pytest.approx(2000, abs=2)
    assert ref['expected'] == pytest.approx(2000, abs=2)
    assert got['largest_gap_s'] == pytest.approx(ref['largest_gap_s'])
    assert got['largest_gap_s'] == pytest.approx(0.12, abs=2e-3)
