# Copyright 2026 The yaw_predictor authors
# SPDX-License-Identifier: Apache-2.0
"""
The node's supervisor without ROS: fusion, refusals, the time-jump restart, outputs.

A Supervisor is fed a coast sample by sample as the node feeds it decoded messages;
its updates are compared with a StreamingPredictor fed the same samples directly.
"""

import math
from pathlib import Path
from statistics import NormalDist

import numpy as np
import pytest
import yaml

from yaw_predictor.prediction.fusion import Gates
from yaw_predictor.prediction.job import ForecastJob
from yaw_predictor.prediction.streaming import StreamingPredictor
from yaw_predictor.ros import supervisor as S

EPOCH_NS = 1_000_000_000   # stamps are flight time + 1 s
# The node's defaults without rclpy (params.py declares them; test_node checks that
# config/params.yaml holds the same).
DEFAULTS = yaml.safe_load((Path(__file__).resolve().parents[2] / 'config' / 'params.yaml')
                          .read_text())['yaw_predictor_node']['ros__parameters']


def ns_of(t):
    return int(round(t * 1e9)) + EPOCH_NS


class Events(list):
    """notify(kind, text) recorded."""

    def __call__(self, kind, text):
        self.append((kind, text))

    def kinds(self):
        return [k for k, _ in self]


@pytest.fixture(scope='module')
def flight(default_case, make_flight):
    return make_flight(default_case.path, 25.0, t_end=8.0)


def make(default_case, mono=None, **config):
    c = dict(DEFAULTS)
    c.update(config)
    events = Events()
    kw = {} if mono is None else {'monotonic_ns': mono}
    sup = S.Supervisor(c, default_case.vehicle, default_case.atmosphere, notify=events, **kw)
    return sup, events


def tick(sup, flight, i, ns=None, velocity=None, publish=True):
    """Offer sample i as the node does (velocity carries the newest stamp); outputs."""
    t, h, vx, vy, vz, p = flight.sample(i)
    ns = ns_of(t) if ns is None else ns
    outs = [sup.take('altitude', ns - 1_000_000, h, True),
            sup.take('roll_rate', ns - 1_000_000, p, True),
            sup.take('velocity', ns, velocity or (vx, vy, vz), True)]
    outs = [o for o in outs if o is not None]
    if publish:
        for est, stamp in outs:
            sup.mark_published(est, stamp)
    return outs


def test_updates_are_those_of_the_predictor_fed_directly(default_case, flight):
    """update_rate mode (step per tick): each update is the flight's sample, exactly."""
    sup, _ = make(default_case)
    sup.update_on_input = False
    ref = StreamingPredictor(default_case.vehicle, default_case.atmosphere,
                             initial_yaw=complex(0.0, math.radians(DEFAULTS['initial_yaw_deg'])),
                             derivative_spacing=DEFAULTS['derivative_spacing'],
                             min_speed=DEFAULTS['min_speed'],
                             gravity_damping=DEFAULTS['gravity_damping'],
                             path_curvature=DEFAULTS['path_curvature'])
    for i in range(100):
        t, h, vx, vy, vz, p = flight.sample(i)
        ns = ns_of(t)
        for topic, value in (('altitude', h), ('roll_rate', p), ('velocity', (vx, vy, vz))):
            assert sup.take(topic, ns, value, True) is None
        est, stamp = sup.step()
        assert stamp == ns
        want = ref.update(sup.rel(ns), h, vx, vy, vz, p)
        assert (est.lower, est.upper, est.nutation_rate, est.delta_max) == \
            (want.lower, want.upper, want.nutation_rate, want.delta_max)
    assert sup.step() is None and sup.inputs_merged == 1   # nothing newer: merged
    assert sup.received == dict.fromkeys(S.TOPICS, 0)      # counted by the node


def test_one_update_per_tick_and_the_outputs(default_case, flight):
    sup, events = make(default_case)
    outs = [o for i in range(50) for o in tick(sup, flight, i)]
    # The first tick completes the inputs on velocity; then each altitude (1 ms older
    # than the tick's velocity, newer than the last) and each velocity advances.
    assert len(outs) == 1 + 2 * 49 and sup.published == len(outs)
    est, ns = outs[-1]
    assert ns == ns_of(flight.t[49]) and sup.last_stamp_ns == ns
    vectors = sup.outputs(est)
    assert len(vectors) == len(S.VECTOR_OUTPUTS) == 3
    assert [t for t, _ in S.VECTOR_OUTPUTS] == ['~/yaw_bounds', '~/modal_frequencies',
                                                '~/yaw_bounds_confidence']
    (lo, up, peak), (nut, prec, dmax), (lo_c, up_c, peak_c) = vectors
    assert (lo, up, nut, prec, dmax) == (est.lower, est.upper, est.nutation_rate,
                                         est.precession_rate, est.delta_max)
    assert peak == up   # no forecast yet
    # At bound_confidence: outside the nominal bounds, by the model error at least.
    z = NormalDist().inv_cdf(DEFAULTS['bound_confidence'])
    assert lo_c <= lo and up_c >= up * math.exp(0.999 * z * DEFAULTS['model_error'])
    assert up_c > up and peak_c == up_c
    assert not events and sup.faults.rejections == 0
    assert sup.streams['velocity'].summary()['expected'] == 50


def test_a_refused_sample_leaves_the_state_as_it_was(default_case, flight):
    clean, _ = make(default_case)
    dirty, events = make(default_case)
    for i in range(30):
        tick(clean, flight, i)
        tick(dirty, flight, i)
        if i == 20:
            ns = ns_of(flight.t[i]) + 500_000
            assert dirty.take('altitude', ns, math.nan, True) is None
            assert dirty.take('velocity', ns, (1e8, 0.0, 1.0), True) is None
    assert events == [('refused', 'altitude: non-finite value nan'),
                      ('refused', 'velocity: speed 1e+08 m/s above max_speed 12000 m/s')]
    f = dirty.faults
    assert f.rejections == 2 and f.last_rejection.startswith('velocity: speed')
    assert dict(dirty.fusion.rejected) == {('altitude', 'non-finite'): 1,
                                           ('velocity', 'speed-range'): 1}
    assert dirty.last_estimate.upper == clean.last_estimate.upper
    assert dirty.published == clean.published


def test_before_the_clock_nothing_is_used(default_case):
    sup, events = make(default_case)
    assert sup.take('altitude', 0, 9000.0, False) is None
    sup.take_measured(0, 0.0, 0.001)
    assert sup.waiting_for_clock == 2 and sup.fusion.latest['altitude'] is None
    assert sup.stamp_ns == dict.fromkeys(S.TOPICS) and not events


def test_time_jumping_back_restarts_the_flight(default_case, flight):
    sup, events = make(default_case)
    first = [(ns, est.upper) for i in range(40) for est, ns in tick(sup, flight, i)]
    accepted = sum(sup.fusion.accepted.values())
    second = [(ns, est.upper) for i in range(40) for est, ns in tick(sup, flight, i)]
    assert sup.flight_restarts == 1
    assert [k for k in events.kinds()] == ['restarted']
    assert 'time jumped back' in events[0][1]
    # The same flight again from the same stamps: the same outputs.
    assert second == first
    # Counters are those since start-up.
    assert sum(sup.fusion.accepted.values()) == 2 * accepted
    assert sup.streams['velocity'].summary()['received'] == 40


def test_a_stopped_input_is_stale(default_case, flight):
    sup, events = make(default_case)
    for i in range(10):
        tick(sup, flight, i)
    n = sup.published
    outs = []
    for i in range(10, 40):   # roll_rate stops: its age passes stale_timeout (0.5 s)
        t, h, vx, vy, vz, p = flight.sample(i)
        ns = ns_of(t)
        outs += [o for o in (sup.take('altitude', ns - 1_000_000, h, True),
                             sup.take('velocity', ns, (vx, vy, vz), True)) if o]
    assert 0 < len(outs) <= 2 * 13
    assert sup.stale_inputs == ['roll_rate'] and events.kinds() == ['stale']
    assert sup.forecast_job() is None   # nothing to forecast from stale inputs
    assert n < sup.published + len(outs)


def test_forecast_job_and_its_result(default_case, flight):
    sup, _ = make(default_case, forecast_spin='constant_p')
    assert sup.forecast_job() is None
    for i in range(50):
        tick(sup, flight, i)
    job = sup.forecast_job()
    assert isinstance(job, ForecastJob) and job.stamp_ns == sup.last_stamp_ns
    p = sup.predictor
    assert job.state == p.state() and job.spin == 'constant_p'
    assert job.atmosphere_mapping == {'model': 'us76'} and job.vehicle is sup.vehicle
    fc = job.run()
    rows = sup.forecast_done(job.stamp_ns, fc)
    assert rows.shape[0] == 6 and np.all(np.isfinite(rows))   # with the bounds at p
    assert sup.forecast_result is fc and sup.forecast_stamp_ns == job.stamp_ns
    # The peak ahead goes into ~/yaw_bounds' z.
    est, ns = tick(sup, flight, 50)[-1]
    (lo, up, peak), _, (lo_c, up_c, peak_c) = sup.outputs(est)
    assert peak == max(up, fc.peak_after(est.t))
    # ... and the forecast's band at p into ~/yaw_bounds_confidence.
    assert lo_c <= lo and up < up_c <= peak_c and peak_c >= float(np.max(fc.upper_conf[-1:]))
    # A forecast of a flight since restarted (its stamp far ahead of the newest) is dropped.
    sup.restart('test')
    assert sup.forecast_result is None
    assert sup.forecast_done(job.stamp_ns, fc) is None and sup.forecast_result is None
    sup.forecast_failed('x')
    assert sup.forecasts_failed == 1


def test_measured_yaw_refits_and_bad_stamps_are_refused(default_case, flight):
    sup, events = make(default_case)
    for i in range(20):
        tick(sup, flight, i)
        ns = ns_of(flight.t[i])
        sup.take_measured(ns, 0.001 * math.cos(i), 0.001 * math.sin(i))
    assert sup.predictor.fit_source == 'measured' and not events
    sup.take_measured(ns, 0.001, 0.0)   # the same stamp again
    assert events.kinds() == ['refused'] and 'yaw_measured' in events[0][1]
    assert sup.stamp_ns['yaw_measured'] == ns


def test_parameter_changes_apply_to_the_prediction(default_case, flight):
    sup, events = make(default_case)
    for i in range(20):
        tick(sup, flight, i)
    fusion, old = sup.fusion, sup.predictor
    sup.config['max_speed'] = 5000.0
    sup.apply({'max_speed': 5000.0}, {})
    assert sup.fusion is fusion and sup.fusion.gates == Gates(max_speed=5000.0)
    assert sup.predictor is old
    stiff = default_case.vehicle.with_aero(CM_alpha=-40.0)
    loaded = {'vehicle': stiff}
    sup.apply({'vehicle_file': 'stiff.yaml'}, loaded)
    assert not loaded and sup.vehicle is stiff
    assert sup.predictor is not old and sup.predictor.vehicle is stiff
    assert 0 < sup.predictor.samples <= old.samples   # the path replayed (thinned)
    assert events.kinds() == ['info'] and 're-built over' in events[0][1]
    sup.config['diagnostic_period'] = 3.0
    sup.apply({'diagnostic_period': 3.0}, {})
    assert sup.faults.hold_s == 3.0


def test_faults_hold_for_the_period():
    now = [10_000]
    f = S.Faults(2.0, monotonic_ns=lambda: now[0])
    f.refused('altitude: x')
    assert f.rejections == 1 and f.rejection_hold_ns == 10_000 + 2_000_000_000
    text = f.exception('cb', ValueError('bad'))
    assert text == 'cb: ValueError: bad' == f.last_callback_error and f.callback_errors == 1


def test_config_mappings():
    c = dict(DEFAULTS, atmosphere='exponential', rho0=1.2, scale_height=7000.0)
    assert S.atmosphere_mapping(c) == {'model': 'exponential', 'rho0': 1.2,
                                       'scale_height': 7000.0, 'speed_of_sound': 300.0}
    assert S.atmosphere_mapping(DEFAULTS) == {'model': 'us76'}
    assert S.gates(dict(DEFAULTS, gate_slack=0.25)) == Gates(gate_slack=0.25)
    assert set(S.GATE_KEYS) <= set(DEFAULTS) and set(S.REBUILD_KEYS) <= set(DEFAULTS)
