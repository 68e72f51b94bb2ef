# Copyright 2026 The yaw_predictor authors
# SPDX-License-Identifier: Apache-2.0
"""
Validate the IMU fit against RocketPy 6-DOF coasts: no yaw_measured, only the IMU.

For each case of validation/cases/ (--cases): fly it in RocketPy, write the flight
as the node's inputs with the Imu of RocketPy's body rates (w3, w1, w2 in REP 103
axes) and specific forces (rocketpy_io.imu_at_nodes) on roll_rate, PointStamped
altitude and Vector3Stamped velocity, and no yaw_measured; per noise setting
('none', and 'tactical': the node's default densities, gyro 1e-4 rad/s/sqrt(Hz),
accelerometer 1e-3 m/s^2/sqrt(Hz), with transverse biases 5e-4 / -3e-4 rad/s and
0.02 / -0.01 m/s^2). Then

- replay: the MCAP read back (io.flight_io.read_flight) and re-predicted
  (replay.offline.predict_flight, default configuration) with each IMU source
  (rates, accelerations, both), scored against the 6-DOF total yaw by
  replay.offline.flight_metrics (coverage by the bounds at 0.95 after the fit window
  and a nutation cycle, the median upper bound at 0.95 over the local peaks);
- live (--live): the node started and the flight played into it at --rate, as
  validate_node_live.py does (its play_live and score): ~/yaw_bounds_confidence and
  the forecast at 0.95 against the 6-DOF total yaw, with the node's default imu_fit
  (both).

Prints a Markdown table and writes the scores as JSON (--json, default
<out>/imu_scores.json). Needs the RocketPy extra.

Usage: python validation/validate_imu_fit.py [--cases NAME ...] [--live] [--rate 5]
       [--noise none tactical] [--out DIR]
"""

import argparse
import json
import math
from pathlib import Path
import sys
import time

import numpy as np

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(HERE))

TACTICAL = {'gyro_noise_density': 1e-4, 'accel_noise_density': 1e-3,
            'gyro_bias': [0.0, 5e-4, -3e-4], 'accel_bias': [0.0, 0.02, -0.01]}
IMU_RATE_HZ = 200.0
SOURCES = ('rates', 'accelerations', 'both')


def fly(case_path, out_dir, noises):
    """Fly a case once; write <case>_imu_<noise>.mcap per noise and the vehicle file."""
    import yaml

    from yaw_predictor.analysis.sixdof.cases import load_sixdof_case, run_case
    from yaw_predictor.analysis.sixdof.rocketpy_io import (
        flight_from_rocketpy, vehicle_mapping_from_rocket)
    from yaw_predictor.flight.imu_sensor import imu_config_from_mapping
    from yaw_predictor.flight.simulation import DEFAULT_RATES_HZ, SimulationConfig
    from yaw_predictor.io.flight_io import STAMPED_TYPE_OF, write_flight

    case = load_sixdof_case(case_path)
    t0 = time.perf_counter()
    flight, rocket, _ = run_case(case)
    run_s = time.perf_counter() - t0
    mapping = vehicle_mapping_from_rocket(rocket, name=case.name)
    vehicle_path = out_dir / f'{case.name}_vehicle.yaml'
    with open(vehicle_path, 'w') as f:
        yaml.safe_dump(mapping, f, sort_keys=False)
    sol = np.asarray(flight.solution)
    out = {}
    for noise in noises:
        imu = {'rate_hz': IMU_RATE_HZ, **(TACTICAL if noise == 'tactical' else {})}
        cfg = SimulationConfig(rates_hz=dict(DEFAULT_RATES_HZ, yaw_measured=0.0),
                               imu=imu_config_from_mapping(imu), seed=7)
        sim = flight_from_rocketpy(flight, cfg)
        path = out_dir / f'{case.name}_imu_{noise}.mcap'
        path.unlink(missing_ok=True)
        path = Path(write_flight(sim, path, types=STAMPED_TYPE_OF))
        start = sim.config.start_stamp_s
        out[noise] = {
            'name': f'{case.name}_imu_{noise}', 'flight_path': path,
            'vehicle_path': vehicle_path, 'sim': sim,
            'truth_t': sim.truth_time + start, 'truth_xi': sim.truth_xi,
            'last_velocity_stamp': float(sim.series['velocity'].time[-1] + start),
            'sent': {k: int(len(s.time)) for k, s in sim.series.items() if k != 'imu'},
            'flight': {'rocketpy_run_s': run_s, 'coast_s': float(sol[-1, 0] - sol[0, 0]),
                       'altitude_range_m': [float(sol[0, 3]), float(sol[:, 3].max())]}}
    return case.name, out


def replay_scores(fl):
    """Replay the written flight with each IMU source; return {source: scores}."""
    from yaw_predictor.analysis.replay.offline import flight_metrics, predict_flight
    from yaw_predictor.environment.atmosphere import atmosphere_from_mapping
    from yaw_predictor.flight.vehicle import load_vehicle
    from yaw_predictor.io.flight_io import read_flight
    from yaw_predictor.io.series import TopicSeries

    series, _ = read_flight(fl['flight_path'])
    vehicle = load_vehicle(fl['vehicle_path'])
    atmosphere = atmosphere_from_mapping({'model': 'us76'})
    start = fl['sim'].config.start_stamp_s
    truth = dict(series, yaw_measured=TopicSeries(
        time=fl['truth_t'], values=np.stack([fl['truth_xi'].real, fl['truth_xi'].imag], 1)))
    out = {}
    for source in SOURCES:
        t0 = time.perf_counter()
        pred = predict_flight(series, vehicle, atmosphere, imu_source=source)
        cost = time.perf_counter() - t0
        m = flight_metrics(truth, pred)
        out[source] = {
            'coverage_conf': m.get('coverage_confidence'),
            'up_over_peak_conf': m.get('upper_bound_ratio_median_confidence'),
            'coverage_nominal': m.get('coverage'),
            'up_over_peak_nominal': m.get('upper_bound_ratio_median'),
            'fit': {k: v for k, v in pred.fit.items() if k not in ('path_curvature',)},
            'replay_s': cost, 'scored_from_s': m.get('metrics_start_s', math.nan) - start}
    return out


def main(argv=None):
    """Run the validation (module docstring); return the exit status."""
    ap = argparse.ArgumentParser(description=__doc__.strip().splitlines()[0])
    ap.add_argument('--cases', nargs='*', default=['fast_spin_4in_apogee',
                                                   'slow_spin_large_apogee'])
    ap.add_argument('--noise', nargs='*', default=['none', 'tactical'],
                    choices=['none', 'tactical'])
    ap.add_argument('--live', action='store_true', help='also play each flight live')
    ap.add_argument('--rate', type=float, default=5.0)
    ap.add_argument('--out', type=Path, default=ROOT / 'out' / 'validation_imu')
    ap.add_argument('--json', type=Path, default=None)
    args = ap.parse_args(argv)
    import validate_node_live as live

    args.out.mkdir(parents=True, exist_ok=True)
    results = {}
    watch = env = lease = None
    if args.live:
        env, lease = live.ros_environment(None)
        watch = live.OutputWatch()
    try:
        for path in live.case_paths(args.cases):
            print(f'{path.stem}: flying', flush=True)
            name, flights = fly(path, args.out, args.noise)
            for noise, fl in flights.items():
                rec = {'replay': replay_scores(fl), 'flight': fl['flight']}
                for s, r in rec['replay'].items():
                    print(f'  {noise:8s} replay {s:13s} coverage {r["coverage_conf"]:.3f} '
                          f'upper/peak {r["up_over_peak_conf"]:.3f}', flush=True)
                if args.live:
                    played = live.play_live(fl, args.out, args.rate, watch, env)
                    res = live.score(fl, played['recording'])
                    rec['live'] = {k: res[k] for k in (
                        'cov_conf', 'cov_conf_at_output', 'up_over_peak_conf_median',
                        'cov_nominal', 'up_over_peak_nominal_median', 'fc_coverage',
                        'fc_peak_ratio_median', 'outputs', 'forecasts',
                        'diagnostics_last') if k in res}
                    rec['live']['recording'] = str(played['recording'])
                    print(f'  {noise:8s} live   both          {rec["live"]}', flush=True)
                results[f'{name}/{noise}'] = rec
    finally:
        if watch is not None:
            watch.close()
        if lease is not None:
            lease.release()
    path = args.json or args.out / 'imu_scores.json'
    path.write_text(json.dumps({'command': sys.argv, 'cases': results}, indent=1,
                               default=str) + '\n')
    print(f'wrote {path}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
