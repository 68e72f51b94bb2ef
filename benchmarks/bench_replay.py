# Copyright 2026 The yaw_predictor authors
# SPDX-License-Identifier: Apache-2.0
"""
Benchmark: offline replay of a 600 s flight beside a plain mcap read of the same file.

The flight: a straight climb at 1000 m/s and 10 deg over US76 (long enough for 600 s),
roll rate 1 kHz, velocity 100 Hz, altitude 20 Hz, yaw_measured 100 Hz, written once by
`write_flight`. Timed in the same run, medians of --repeat:
- mcap's own reader iterating every message (the I/O floor the issue names);
- replay core: read_flight + predict_flight + flight_metrics;
- the whole `replay` (also predictions.mcap, report.md and four PNG plots).
Prints messages per second, multiple of real time and the ratios to the floor.
"""

import argparse
from pathlib import Path
import tempfile

from mcap.reader import make_reader

from timing import median_time
from yaw_predictor.analysis.replay.offline import flight_metrics, predict_flight
from yaw_predictor.analysis.replay.pipeline import replay
from yaw_predictor.environment.atmosphere import us76
from yaw_predictor.flight.case import case_from_mapping, default_case_path
from yaw_predictor.flight.simulation import simulate, simulation_config_from_mapping
from yaw_predictor.io.flight_io import read_flight, write_flight


def simulated_flight(seconds):
    """Return (case, SimulatedFlight) of a straight 10 deg climb lasting `seconds`."""
    case = case_from_mapping({
        'vehicle': 'sounding_rocket_9in.yaml', 'atmosphere': {'model': 'us76'},
        'trajectory': {'model': 'straight', 'altitude0': 5000.0, 'speed': 1000.0,
                       'gamma_deg': 10.0, 'roll_rate': 18.85},
        'initial_yaw': {'alpha_deg': 2.0},
        'output': {'until_altitude': 5000.0 + 1000.0 * seconds * 0.17365 + 1.0,
                   'points': 4000}}, default_case_path().parent)
    cfg = simulation_config_from_mapping({'rates_hz': {'altitude': 20, 'velocity': 100,
                                                       'roll_rate': 1000,
                                                       'yaw_measured': 100}})
    return case, simulate(case, cfg)


def make_flight(seconds, path):
    """Return (case, path) of that flight written as one MCAP file at `path`."""
    case, flight = simulated_flight(seconds)
    return case, write_flight(flight, path)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[1])
    ap.add_argument('--seconds', type=float, default=600.0)
    ap.add_argument('--repeat', type=int, default=3)
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as d:
        print(f'simulating and writing a {args.seconds:g} s flight ...', flush=True)
        case, path = make_flight(args.seconds, Path(d) / 'flight.mcap')
        size = path.stat().st_size

        def floor():
            n = 0
            with open(path, 'rb') as f:
                for _ in make_reader(f).iter_messages():
                    n += 1
            return n

        n = floor()
        t_floor = median_time(floor, args.repeat, warmup=0)

        def core():
            series, _ = read_flight(path)
            pred = predict_flight(series, case.vehicle, us76())
            return flight_metrics(series, pred)

        t_core = median_time(core, args.repeat, warmup=0)
        t_full = median_time(lambda: replay(path, Path(d) / 'rep', case.vehicle, us76(),
                                            quiet=True), args.repeat, warmup=0)
    print(f'file: {n} messages, {size / 2**20:.1f} MiB, {args.seconds:g} s of flight')
    print(f'{"":34s} {"median s":>9s} {"msg/s":>10s} {"x real time":>12s} '
          f'{"/ floor":>8s}')
    for name, t in (('plain mcap read (I/O floor)', t_floor),
                    ('replay core (read+predict+metrics)', t_core),
                    ('replay, with report and plots', t_full)):
        print(f'{name:34s} {t:9.3f} {n / t:10.0f} {args.seconds / t:12.0f} '
              f'{t / t_floor:8.2f}')
    print('goal: >= 200x real time and within 3x of the I/O floor')


if __name__ == '__main__':
    main()
