# Copyright 2026 The yaw_predictor authors
# SPDX-License-Identifier: Apache-2.0
"""
The /diagnostics rules without ROS: levels, messages and key/values of a Supervisor.

The builder reads the supervisor's Status snapshot (Supervisor.status()).

The supervisor is fed a real coast (test_supervisor's tick); the monotonic clock is a
variable, so that the hold of a fault and the wall-clock silence are checked exactly.
"""

import math

import pytest
from test_supervisor import DEFAULTS, Events, ns_of, tick

from yaw_predictor.ros import diagnostics as D
from yaw_predictor.ros import supervisor as S


class Clock:
    def __init__(self):
        self.ns = 1_000_000_000_000

    def __call__(self):
        return self.ns


@pytest.fixture(scope='module')
def flight(default_case, make_flight):
    return make_flight(default_case.path, 25.0, t_end=30.0)


def make(default_case, **config):
    mono = Clock()
    c = dict(DEFAULTS, resonance_band=0.0)   # the coast starts near roll resonance
    c.update(config)
    sup = S.Supervisor(c, default_case.vehicle, default_case.atmosphere, notify=Events(),
                       monotonic_ns=mono)
    return sup, D.DiagnosticsBuilder(), mono


def build(b, sup, mono, now_ns=None, recording=D.Recording()):
    now = sup.last_stamp_ns if now_ns is None else now_ns
    return b.build(sup.status(), now, 'yaw_predictor_node', recording, mono_ns=mono.ns)


def test_waiting_for_the_clock_and_for_inputs(default_case, flight):
    sup, b, mono = make(default_case)
    r = build(b, sup, mono, now_ns=0)
    assert (r.level, r.message) == (D.STALE, 'waiting for /clock (use_sim_time)')
    assert r.name == D.STATUS_NAME and r.hardware_id == default_case.vehicle.name
    t, h = flight.t[0], flight.altitude[0]
    sup.take('altitude', ns_of(t), float(h), True)
    r = build(b, sup, mono, now_ns=ns_of(t))
    assert r.message == 'waiting for input: velocity, roll_rate' and r.level == D.STALE
    v = dict(r.values)
    assert v['regime'] == 'none' and v['yaw upper [rad]'] == 'none'
    assert v['node'] == 'yaw_predictor_node' and v['recording'] == 'off'


def test_a_flight_reports_its_state_and_every_key(default_case, flight):
    sup, b, mono = make(default_case)
    for i in range(40):
        tick(sup, flight, i)
    r = build(b, sup, mono)
    assert r.level == D.OK and r.message == 'ok'
    v = dict(r.values)
    keys = [k for k, _ in r.values]
    assert len(keys) == len(set(keys))
    est = sup.last_estimate
    assert v['regime'] == est.regime == 'convergent'
    assert float(v['yaw upper [rad]']) == pytest.approx(est.upper, rel=1e-5)
    assert v['outputs published'] == str(sup.published) == v['samples'] == '79'
    assert v['inputs accepted'] == '120' and v['time to critical [s]'] == 'none'
    for t in ('altitude', 'velocity', 'roll_rate'):
        assert v[f'expected {t} (from the stamps)'] == '40'
        assert float(v[f'largest gap {t} [s]']) == pytest.approx(0.04, rel=1e-3)
    assert v['age velocity [s]'] == '0.0000' and v['age yaw_measured [s]'] == 'none'
    # The model in force, the forcing's share and where the linear theory stops.
    assert (v['gravity_damping'], v['path_curvature']) == ('true', 'true')
    assert float(v['yaw forced share [rad]']) == pytest.approx(est.forced, rel=1e-5)
    assert v['beyond linear theory'] == 'no' and v['beyond linear theory from [m]'] == 'none'
    # The IMU fit's state: none of its readings yet, then what it made of one.
    assert v['IMU fit'] == 'no IMU transverse readings'
    nan = float('nan')
    sup.take_imu(sup.last_stamp_ns, (18.85, nan, nan), (nan, nan, nan))
    imu = dict(build(b, sup, mono).values)['IMU fit']
    assert imu == sup.imu_status and imu != 'no IMU transverse readings'
    sup.config['resonance_band'] = 0.2
    r = build(b, sup, mono)
    assert r.level == D.WARN
    assert r.message == f'roll rate near the pitch frequency (margin {est.resonance_margin:.3f})'


def test_refusals_are_an_error_held_for_the_period(default_case, flight):
    sup, b, mono = make(default_case, diagnostic_period=1.0)
    for i in range(20):
        tick(sup, flight, i)
    sup.take('altitude', sup.last_stamp_ns + 1000, math.inf, True)
    r = build(b, sup, mono)
    assert r.level == D.ERROR
    assert r.message == ('invalid input: 1 sample(s) refused since the last report (1 in '
                         'all), last: altitude: non-finite value inf')
    assert dict(r.values)['rejected altitude non-finite'] == '1'
    mono.ns += 900_000_000   # still within diagnostic_period of the refusal
    r = build(b, sup, mono)
    assert r.level == D.ERROR and r.message.startswith('invalid input: 0 sample(s)')
    mono.ns += 200_000_000
    assert build(b, sup, mono).level == D.OK


def test_an_exception_is_an_error_most_severe_first(default_case, flight):
    sup, b, mono = make(default_case)
    for i in range(20):
        tick(sup, flight, i)
    sup.faults.exception('_drain_inputs', OverflowError('complex exponentiation'))
    r = build(b, sup, mono, recording=D.Recording('/tmp/r.mcap', None, 3))
    assert r.level == D.ERROR
    assert r.message == ('internal error: 1 exception(s) caught in callbacks, last: '
                         '_drain_inputs: OverflowError: complex exponentiation; still '
                         'running; recording dropped 3 message(s)')
    assert dict(r.values)['callback exceptions'] == '1'
    assert dict(r.values)['recording'] == '/tmp/r.mcap'
    r = build(b, sup, mono, recording=D.Recording('failed', 'record_path: no dir'))
    assert r.message.startswith('internal error: ')   # held: ERROR, listed first
    assert r.message.endswith('; recording failed (record_path: no dir); still predicting')


def test_stale_inputs_and_a_silent_wall_clock(default_case, flight):
    sup, b, mono = make(default_case)
    for i in range(20):
        tick(sup, flight, i)
    now = sup.last_stamp_ns
    r = build(b, sup, mono, now_ns=now + 600_000_000)   # every input 0.6 s old
    assert r.level == D.STALE and r.message.startswith('stale input: altitude (0.601 s), ')
    assert r.message.endswith('older than stale_timeout 0.5 s: no output')
    mono.ns += 2_500_000_000   # /clock stopped: the node clock stands, the wall goes on
    r = build(b, sup, mono, now_ns=now)
    assert r.level == D.STALE
    assert r.message == 'no input accepted for 2.5 s of wall-clock time: no output'


def test_stopped_output_is_an_error(default_case, flight):
    sup, b, mono = make(default_case)
    for i in range(20):
        tick(sup, flight, i)
    update = sup.predictor.update
    sup.predictor.update = lambda *a: None   # every update refused from here on
    sup.predictor.last_rejection = 'injected refusal'
    for i in range(20, 40):
        tick(sup, flight, i)
    sup.predictor.update = update
    newest = sup.newest_ns()
    r = build(b, sup, mono, now_ns=newest)
    mono.ns += 2_000_000_000   # past the hold of the refusals
    r = build(b, sup, mono, now_ns=newest)
    assert r.level == D.ERROR
    assert r.message.startswith('output stopped: nothing published for the last 0.8 s of '
                                'fresh input (last update refused: injected refusal')


def test_the_forecast_warning_and_the_yaw_limit(default_case, flight):
    sup, b, mono = make(default_case, yaw_limit_deg=0.0)
    for i in range(100):
        tick(sup, flight, i)
    job = sup.forecast_job()
    sup.forecast_done(job.stamp_ns, job.run())
    fc = sup.forecast_result
    r = build(b, sup, mono)
    v = dict(r.values)
    assert fc.crossing is not None and r.level == D.WARN
    assert r.message.startswith('critical density in ') and 'km: motion diverges above' \
        in r.message
    ttg = float(v['time to critical [s]'])
    t_now = (sup.last_stamp_ns - sup.epoch_ns) * 1e-9
    assert ttg == pytest.approx(fc.crossing.time - t_now, abs=1e-3)
    upper, peak = float(v['yaw upper [rad]']), float(v['predicted peak ahead [rad]'])
    assert peak > upper and v['yaw limit [rad]'] == 'none'
    assert peak == pytest.approx(D.peak_ahead(sup.last_estimate, fc, t_now)[0], rel=1e-5)
    limit = math.degrees(0.5 * (upper + peak))
    sup.config['yaw_limit_deg'] = limit
    r = build(b, sup, mono)
    assert r.level == D.ERROR and r.message.startswith(
        f'yaw limit: predicted peak upper bound {math.degrees(peak):.3g} deg at ')
    assert f'above yaw_limit_deg {limit:g}' in r.message


def test_a_level_change_is_noticed_once_reported(default_case, flight):
    sup, b, mono = make(default_case)
    for i in range(10):
        tick(sup, flight, i)
    est = sup.last_estimate
    assert b.changed(est, None, sup.config['delta_warn'])   # nothing reported yet
    st = sup.status()
    b.build(st, sup.last_stamp_ns, 'yaw_predictor_node', mono_ns=mono.ns)
    b.reported(st)
    assert not b.changed(est, None, sup.config['delta_warn'])
    sup.config['delta_warn'] = 0.0       # the accuracy warning now applies
    assert b.changed(est, None, sup.config['delta_warn']) and D.level_key(est, None, 0.0)[2]
    # The key reported is that of the status built, not of the supervisor later on.
    assert st.config['delta_warn'] == DEFAULTS['delta_warn'] != 0.0
    b.reported(st)
    assert b.changed(est, None, 0.0)


def test_fmt():
    assert D.fmt(None) == D.fmt(math.nan) == D.fmt(math.inf) == 'none'
    assert D.fmt(1.23456789) == '1.23457' and D.fmt(2.0, '.1f') == '2.0'
