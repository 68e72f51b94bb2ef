# Copyright 2026 The yaw_predictor authors
# SPDX-License-Identifier: Apache-2.0
"""
The `yaw-predictor` command line: thin layer over the library.

Exit status: 0 success, 2 bad input (one line on stderr naming the problem), 1 other
failures (one line too; YAW_PREDICTOR_TRACEBACK=1 adds the traceback). Every output is
checked before the work starts; an existing output is refused unless --force.
"""

import argparse
import importlib.util
import math
import os
from pathlib import Path
import sys
import tempfile

from yaw_predictor.errors import InputError

EXIT_BAD_INPUT = 2
EXIT_FAILURE = 1
# What `replay --report DIR` writes there (replay/pipeline.py, replay/report.py).
REPORT_FILES = ('metrics.json', 'report.md', 'bounds.png', 'frequencies.png', 'density.png',
                'wkb_delta.png', 'predictions.mcap')
IDENTIFY_FILES = ('identify.json', 'vehicle_identified.yaml', 'identify.png')


class UsageError(InputError):
    """A command line argparse refuses (unknown option, bad value)."""


class _Parser(argparse.ArgumentParser):
    """argparse with its errors as one line (main prints it) instead of usage + exit."""

    def error(self, message):
        raise UsageError(f'{message} (see {self.prog} --help)')


def _finite(text):
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f'expected a number, got {text!r}') from None
    if not math.isfinite(v):
        raise argparse.ArgumentTypeError(f'expected a finite number, got {text!r}')
    return v


def _positive(text):
    v = _finite(text)
    if not v > 0:
        raise argparse.ArgumentTypeError(f'must be positive, got {text!r}')
    return v


def _checked(check, text):
    try:
        return check(_finite(text), 'value')
    except InputError as e:
        raise argparse.ArgumentTypeError(str(e).split(': ', 1)[1]) from None


def _probability(text):
    from yaw_predictor.prediction.confidence import check_confidence
    return _checked(check_confidence, text)


def _model_error(text):
    from yaw_predictor.prediction.confidence import check_model_error
    return _checked(check_model_error, text)


def _seed(text):
    try:
        v = int(text)
    except ValueError:
        v = -1
    if v < 0 or v >= 2**63:
        raise argparse.ArgumentTypeError(f'expected an integer from 0 to 2**63 - 1, '
                                         f'got {text!r}')
    return v


class Outputs:
    """
    The files a command writes, checked before its work starts.

    A target that is a directory, lies under a file, or sits where nothing can be
    written is refused; so is one that exists, unless force (then it is removed by
    `clear()`, just before the work, so that no writer picks another name).
    """

    def __init__(self, force):
        self.force = force
        self.existing = []

    def file(self, path, what):
        """Check one output file; return it as a Path."""
        path = Path(path)
        if path.is_dir():
            raise InputError(f'{what} {path}: is a directory')
        self._writable_base(path, what)
        if path.exists() or path.is_symlink():
            if not self.force:
                raise InputError(f'{what} {path}: exists (pass --force to overwrite it)')
            self.existing.append(path)
        return path

    def directory(self, path, what, names):
        """Check an output directory and the files `names` to be written in it."""
        path = Path(path)
        if path.exists() and not path.is_dir():
            raise InputError(f'{what} {path}: is a file, not a directory')
        self._writable_base(path / 'x', what)
        for name in names:
            f = path / name
            if f.is_dir():
                raise InputError(f'{what} {path}: {f} is a directory')
            if f.exists() or f.is_symlink():
                if not self.force:
                    raise InputError(f'{what} {path}: {name} exists there (pass --force to '
                                     'overwrite)')
                self.existing.append(f)
        return path

    @staticmethod
    def _writable_base(path, what):
        """Refuse path unless its nearest existing parent is a directory we can write in."""
        base = path.absolute().parent
        while not base.exists() and base != base.parent:
            base = base.parent
        if not base.is_dir():
            raise InputError(f'{what} {path}: lies under {base}, which is a file')
        try:
            # A real write, not os.access: root passes os.access on a read-only mount.
            with tempfile.TemporaryFile(dir=base):
                pass
        except OSError as e:
            raise InputError(f'{what} {path}: cannot write in {base} ({e.strerror})') from None

    def clear(self):
        """Remove the existing outputs that --force allows to be replaced."""
        for f in self.existing:
            try:
                f.unlink()
            except FileNotFoundError:
                pass
            except OSError as e:
                raise InputError(f'{f}: cannot replace it ({e.strerror})') from None
        self.existing = []


def _check_plot_format(path, option):
    suffix = Path(path).suffix.lower().lstrip('.')
    if not suffix:
        return
    from matplotlib.backend_bases import FigureCanvasBase
    formats = FigureCanvasBase.get_supported_filetypes()
    if suffix not in formats:
        raise InputError(f'{option} {path}: unknown image format {suffix!r} (one of '
                         f'{", ".join(sorted(formats))})')


def _load_vehicle(path):
    from yaw_predictor.flight.case import load_vehicle_file
    from yaw_predictor.flight.vehicle import default_vehicle_path
    return load_vehicle_file(Path(path) if path else default_vehicle_path())


def _fmt_alt(h):
    return 'none' if h is None else f'{h / 1000.0:.1f} km'


def cmd_predict(args):
    from yaw_predictor.flight.case import default_case_path, load_case
    from yaw_predictor.prediction.batch import predict, write_csv

    case_path = Path(args.case) if args.case else default_case_path()
    case = load_case(case_path)
    outputs = Outputs(args.force)
    out = outputs.file(args.output, '-o')
    if args.plot:
        _check_plot_format(args.plot, '--plot')
        if Path(args.plot).absolute() == out.absolute():
            raise InputError(f'--plot {args.plot}: the same file as -o')
        outputs.file(args.plot, '--plot')
    outputs.clear()
    cols, summary = predict(case, method=args.method)
    out.parent.mkdir(parents=True, exist_ok=True)
    write_csv(out, cols)
    if args.plot:
        from yaw_predictor.plotting.prediction import plot_prediction
        Path(args.plot).parent.mkdir(parents=True, exist_ok=True)
        plot_prediction(cols, summary, args.plot,
                        title=f'{case.name}: {case.vehicle.name}, {args.method}')
    if not args.quiet:
        print(f'yaw-predictor predict: {case.name} ({case.vehicle.name}), '
              f'atmosphere {case.atmosphere.name}, method {args.method}')
        print(f'{"alt km":>8} {"t s":>7} {"Mach":>5} {"lower deg":>10} {"upper deg":>10} '
              f'{"nut Hz":>7} {"prec Hz":>8} {"delta_max":>9}  regime')
        n = len(cols['s_m'])
        for i in list(range(0, n, max(1, n // 12))) + [n - 1]:
            print(f'{cols["altitude_m"][i] / 1000:8.2f} {cols["time_s"][i]:7.2f} '
                  f'{cols["mach"][i]:5.2f} {math.degrees(cols["yaw_lower_rad"][i]):10.4f} '
                  f'{math.degrees(cols["yaw_upper_rad"][i]):10.4f} '
                  f'{cols["nutation_rate_rad_s"][i] / (2 * math.pi):7.3f} '
                  f'{cols["precession_rate_rad_s"][i] / (2 * math.pi):8.3f} '
                  f'{cols["wkb_delta_max"][i]:9.2e}  {cols["regime"][i]}')
        print(f'critical altitude {_fmt_alt(summary["critical_altitude_m"])}; peak upper '
              f'bound {math.degrees(summary["peak_upper_rad"]):.3f} deg at '
              f'{_fmt_alt(summary["peak_upper_altitude_m"])}; path ends at '
              f'{summary["end_reason"]}; wkb_delta_max {summary["wkb_delta_max"]:.2e}'
              + (' (above 0.1: approximation not trusted at the end)'
                 if summary['wkb_delta_max'] > 0.1 else ''))
        if summary.get('path_curvature_forcing'):
            _print_forced(cols, summary)
        print(f'wrote {len(cols["s_m"])} rows to {out}'
              + (f' and the plot to {args.plot}' if args.plot else ''))
    return 0


def _print_forced(cols, summary):
    """Say how much of the bound is the path-curvature forcing, and where it is trusted."""
    import numpy as np
    ok = (np.asarray(cols['wkb_delta_max']) <= 0.1) & (np.asarray(cols['forced_flag']) == 0)
    trusted = (f'{math.degrees(float(np.max(cols["yaw_upper_rad"][ok]))):.3f} deg'
               if ok.any() else 'none')
    flag = summary.get('forced_flag_from_altitude_m')
    print(f'path-curvature forced response up to '
          f'{math.degrees(summary["peak_forced_rad"]):.3f} deg'
          + (f' (linear theory flagged from {_fmt_alt(flag)}: forced_flag)' if flag else '')
          + f'; peak where trusted {trusted}; the free motion peaks at '
          f'{math.degrees(summary["peak_upper_free_rad"]):.3f} deg')


def _parse_index(text, ndim):
    """Parse '--exact I,J' (or 'I' for a 1-D grid) into a tuple of ints."""
    try:
        index = tuple(int(x) for x in str(text).split(','))
    except ValueError:
        raise InputError(f'--exact {text!r}: expected grid indices like 3,4') from None
    if len(index) != ndim:
        raise InputError(f'--exact {text!r}: expected {ndim} index(es) for this grid')
    return index


def cmd_map(args):
    import numpy as np

    from yaw_predictor.apps.progress import stderr_progress
    from yaw_predictor.flight.case import default_case_path, load_case
    from yaw_predictor.io import map_files
    from yaw_predictor.plotting import maps as map_plots
    from yaw_predictor.prediction.maps import grid as maps
    from yaw_predictor.prediction.maps.sweep import build_grid, parse_sweep

    sweeps = [parse_sweep(s) for s in args.sweep]
    case = load_case(Path(args.case) if args.case else default_case_path())
    if args.points is not None:
        if not 3 <= args.points <= 10**6:
            raise InputError(f'--points: expected 3 to 1000000, got {args.points}')
        case.points = args.points
    grid = build_grid(case, sweeps)
    spots = [_parse_index(e, len(grid.shape)) for e in args.exact or []]
    for index in spots:
        grid.flat(index)
    names = ['map.csv', 'map.json'] + (['exact.csv'] if spots else [])
    if not args.no_plots:
        names += [f'{n}.png' for n in map_plots.PLOTS + ('overview',)]
    outputs = Outputs(args.force)
    out = outputs.directory(args.output, '-o', names)
    outputs.clear()
    progress = None if args.quiet else stderr_progress()
    result = maps.evaluate_grid(case, sweeps, progress=progress)
    out.mkdir(parents=True, exist_ok=True)
    map_files.write_map_csv(out / 'map.csv', result)
    map_files.write_map_summary(out / 'map.json', result, case.points)
    written = [out / 'map.csv', out / 'map.json']
    if spots:
        rows = maps.exact_spot_checks(case, result, spots)
        map_files.write_rows_csv(out / 'exact.csv', rows)
        written.append(out / 'exact.csv')
    if not args.no_plots:
        written += map_plots.plot_maps(result, str(out))
    if not args.quiet:
        c = result.columns
        print(f'yaw-predictor map: {case.name}, {result.grid.size} cases x {case.points} '
              f'points in {result.seconds:.2f} s; trusted (wkb_delta_max <= '
              f'{maps.TRUST_LIMIT:g}) at {int(c["trusted"].sum())}; critical altitude at '
              f'{int(np.isfinite(c["critical_altitude_m"]).sum())}; non-oscillatory '
              f'somewhere at {int(c["non_oscillatory"].sum())}; beyond the linear theory '
              f'somewhere at {int(c["beyond_theory"].sum())}; forced response '
              f'{"on" if result.model["path_curvature"] else "off"}')
        for r in rows if spots else []:
            idx = ','.join(str(r[k]) for k in ('i', 'j') if k in r)
            print(f'  exact at [{idx}]: peak amplification wkb '
                  f'{r["wkb_peak_amplification"]:.5g} exact '
                  f'{r["exact_peak_amplification"]:.5g} ({100 * r["peak_rel_diff"]:+.3f} %), '
                  f'wkb_delta_max {r["wkb_delta_max"]:.3g}')
        print('wrote ' + ', '.join(str(p) for p in written))
    return 0


def cmd_simulate(args):
    from yaw_predictor.analysis.replay.pipeline import Progress
    from yaw_predictor.flight.case import default_case_path, load_case
    from yaw_predictor.flight.simulation import simulate, simulation_config_from_mapping
    from yaw_predictor.io.flight_io import write_flight

    case = load_case(Path(args.case) if args.case else default_case_path())
    cfg = simulation_config_from_mapping(case.simulation)
    if args.seed is not None:
        cfg.seed = args.seed
    if args.truth is not None:
        cfg.truth = args.truth
    if cfg.truth == 'rocketpy' and importlib.util.find_spec('rocketpy') is None:
        raise InputError('--truth rocketpy: RocketPy is not installed (pip install -r '
                         'requirements-rocketpy.txt, or make validate-6dof)')
    outputs = Outputs(args.force)
    out = outputs.file(args.output, '-o')
    outputs.clear()
    if cfg.truth == 'rocketpy':   # the 6-DOF lives above flight/: the app picks it
        from yaw_predictor.analysis.sixdof.from_vehicle import coast_flight, rocketpy_coast
        if not args.quiet:
            print('flying the case in RocketPy (6-DOF) ...', file=sys.stderr)
        flight = coast_flight(rocketpy_coast(case), cfg)
    else:
        flight = simulate(case, cfg)
    out.parent.mkdir(parents=True, exist_ok=True)
    prog = Progress('writing', quiet=args.quiet)
    path = write_flight(flight, out, progress=prog)
    prog.done()
    if not args.quiet:
        counts = ', '.join(f'{k} {len(v.time)}' for k, v in flight.series.items())
        print(f'simulated {flight.duration_s:.1f} s of coast ({case.path.end_reason}); '
              f'messages: {counts}')
        if path != out:
            print(f'{out} appeared meanwhile: not overwritten')
        print(f'wrote {path}')
    return 0


def _vehicle_and_atmosphere(args):
    from yaw_predictor.environment.atmosphere import atmosphere_from_mapping

    vehicle = _load_vehicle(args.vehicle)
    if args.atmosphere == 'exponential':
        atm = atmosphere_from_mapping({'model': 'exponential'})
    else:
        atm = atmosphere_from_mapping({'model': 'us76'})
    return vehicle, atm


def cmd_replay(args):
    from yaw_predictor.io.mcap.reader import RecordingOpenError

    if args.live:
        if args.report:
            raise InputError('replay: --report and --live exclude each other')
        from yaw_predictor.ros.live_replay import run_live
        try:
            return run_live(args)
        except RecordingOpenError as e:
            raise InputError(str(e)) from None
    if not args.report:
        raise InputError('replay: give --report DIR (offline) or --live')
    from yaw_predictor.analysis.replay.pipeline import replay
    from yaw_predictor.io.recordings import locate

    vehicle, atm = _vehicle_and_atmosphere(args)
    locate(args.flight)   # a file or bag directory that cannot be a flight: refused here
    outputs = Outputs(args.force)
    outputs.directory(args.report, '--report', REPORT_FILES)
    outputs.clear()
    try:
        res = replay(args.flight, args.report, vehicle, atm, remap=args.remap,
                     fit_window=args.fit_window,
                     initial_yaw=complex(0.0, math.radians(args.initial_yaw_deg)),
                     quiet=args.quiet, gravity_damping=args.gravity_damping,
                     bound_confidence=args.bound_confidence,
                     path_curvature=args.path_curvature,
                     **({} if args.model_error is None else {'model_error': args.model_error}))
    except RecordingOpenError as e:
        raise InputError(str(e)) from None
    m = res.metrics
    if not args.quiet:
        rp = m['replay']
        print(f'replayed {rp["flight_duration_s"]:.1f} s of flight in '
              f'{rp["wall_time_s"]:.2f} s ({rp["flight_duration_s"] / rp["wall_time_s"]:.0f}x '
              f'real time); {res.read_message}')

        def fmt(v):
            return 'n/a' if v is None else f'{v:.3f}'
        print(f'coverage {fmt(m.get("coverage"))} (where trusted '
              f'{fmt(m.get("coverage_trusted"))}), upper/peak median '
              f'{fmt(m.get("upper_bound_ratio_median"))}, critical altitude '
              f'{_fmt_alt(m.get("critical_altitude_m"))}')
        if m.get('coverage_confidence') is not None:
            print(f'at confidence {m["bound_confidence"]:g}: coverage '
                  f'{fmt(m["coverage_confidence"])}, upper/peak median '
                  f'{fmt(m["upper_bound_ratio_median_confidence"])}')
        print(f'report: {res.report_path}\npredictions: {res.predictions_path}')
    return 0


def build_parser():
    p = _Parser(
        prog='yaw-predictor',
        description='Yaw (coning) motion of a spinning rocket ascending through the '
                    'atmosphere: the linear theory of G. W. Stone, its references and '
                    'tools.')
    sub = p.add_subparsers(dest='command', required=True)
    pr = sub.add_parser('predict', help='predict the yaw motion of a case (CSV)')
    pr.add_argument('case', nargs='?', help='case YAML (default: the embedded '
                    'representative 9-inch sounding rocket)')
    pr.add_argument('-o', '--output', default='out/prediction.csv', help='CSV to write '
                    '(default: %(default)s)')
    pr.add_argument('--method', choices=('wkb', 'exact'), default='wkb',
                    help='wkb: closed form (default); exact: numerical solution of Eq. 3')
    pr.add_argument('--plot', metavar='PNG', help='also write a PNG of bounds, frequencies '
                    'and WKB error over altitude')
    pr.add_argument('-q', '--quiet', action='store_true', help='no table on stdout')
    _add_force(pr)
    pr.set_defaults(func=cmd_predict)
    mp = sub.add_parser('map', help='stability maps: sweep one or two parameters (CSV, PNG)')
    mp.add_argument('case', nargs='?', help='case YAML (default: the embedded case)')
    mp.add_argument('--sweep', action='append', required=True, metavar='NAME=START:STOP:N',
                    help='parameter to sweep, N values from START to STOP; once or twice. '
                    'NAME: roll_rate, gamma_deg, altitude0, speed0, CM_alpha, '
                    'CMq_plus_CMalphadot, CMp_alpha')
    mp.add_argument('-o', '--output', default='out/map', help='directory to write '
                    '(default: %(default)s)')
    mp.add_argument('--exact', action='append', metavar='I[,J]', help='also solve grid '
                    'point I,J with the numerical reference (exact.csv); repeatable')
    mp.add_argument('--points', type=int, help='points per case (default: output.points '
                    'of the case)')
    mp.add_argument('--no-plots', action='store_true', help='write map.csv only')
    mp.add_argument('-q', '--quiet', action='store_true', help='no progress or summary')
    _add_force(mp)
    mp.set_defaults(func=cmd_map)
    _add_simulate_replay(sub)
    _add_dispersion(sub)
    _add_info(sub)
    return p


def _add_force(parser):
    parser.add_argument('--force', action='store_true', help='replace outputs that exist '
                        '(without it they are refused, exit 2)')


def cmd_identify(args):
    import json

    import yaml

    from yaw_predictor.analysis.identify import identify, PARAMETERS
    from yaw_predictor.flight.simulation import SimulatedFlight
    from yaw_predictor.io.flight_io import read_flight
    from yaw_predictor.io.mcap.reader import RecordingOpenError
    from yaw_predictor.io.recordings import locate
    from yaw_predictor.plotting.identify import plot_identify

    flight = locate(args.flight)   # before any work, as replay does
    vehicle = _load_vehicle(args.vehicle)
    window = None
    if args.window:
        try:
            window = tuple(float(x) for x in args.window.split(':'))
            assert len(window) == 2 and window[1] > window[0]
            assert all(math.isfinite(x) for x in window)
        except (ValueError, AssertionError):
            raise InputError(f'--window: expected T0:T1 in s with T1 > T0, got '
                             f'{args.window!r}') from None
    fit = tuple(x.strip() for x in args.fit.split(',') if x.strip())
    if not fit or set(fit) - set(PARAMETERS) or len(set(fit)) != len(fit):
        # identify() refuses the same; said here, before the outputs are looked at.
        raise InputError(f'--fit: expected a subset of {",".join(PARAMETERS)}, got '
                         f'{args.fit!r}')
    outputs = Outputs(args.force)
    out = outputs.directory(args.output, '-o', IDENTIFY_FILES)
    outputs.clear()
    try:
        series, report = read_flight(flight, remap=args.remap)
    except RecordingOpenError as e:
        raise InputError(str(e)) from None
    t_first = min(ser.time[0] for ser in series.values()) if series else 0.0
    if window is not None:
        window = (t_first + window[0], t_first + window[1])
    flight = SimulatedFlight(series=series, config=None, duration_s=0.0, truth_time=None,
                             truth_xi=None)
    res = identify(flight, vehicle, fit=fit, window=window,
                   gravity=None if args.gravity == 'none' else args.gravity,
                   path_curvature=args.path_curvature, source=args.source)
    out.mkdir(parents=True, exist_ok=True)
    (out / 'identify.json').write_text(json.dumps(res.summary(), indent=2, default=float))
    (out / 'vehicle_identified.yaml').write_text(yaml.safe_dump(res.vehicle_mapping(),
                                                                sort_keys=False))
    plot_identify(res, out / 'identify.png')
    if not args.quiet:
        print(f'identify: fitted {res.source}, {res.samples} samples, {res.cycles:.1f} cycles, '
              f'reference Mach {res.reference_mach:.2f}; {report.message}')
        print(f'{"":3s} {"fitted":>12s} {"1-sigma":>10s} {"prior":>12s}  unit')
        from yaw_predictor.analysis.identify import UNITS
        for n in res.names:
            print(f'{n:3s} {res.values[n]:12.5g} {res.sigma[n]:10.3g} {res.prior[n]:12.5g}  '
                  f'{UNITS[n]}')
        if res.imu is None:
            print(f'residual rms {res.residual_rms:.3g} rad (noise {res.noise_rms:.3g} rad)'
                  + (f'; {res.note}' if res.note else ''))
        else:
            print('; '.join(f'{k}: residual rms {s["residual_rms"]:.3g} {s["unit"]} per axis '
                            f'(noise {s["noise_rms"]:.3g}, estimated from the readings)'
                            for k, s in res.imu['sensors'].items())
                  + (f'; {res.note}' if res.note else ''))
        print(f'wrote {out / "vehicle_identified.yaml"}, {out / "identify.json"}, '
              f'{out / "identify.png"}')
    return 0


def cmd_info(args):
    from yaw_predictor.io.info import format_info, recording_info
    from yaw_predictor.io.recordings import locate

    print(format_info(recording_info(locate(args.flight), remap=args.remap)))
    return 0


def _add_info(sub):
    inf = sub.add_parser('info', help="a recording's summary (what `ros2 bag info` prints) "
                         'and the topics the predictor would take, with their gaps')
    inf.add_argument('flight', help='a .mcap or .db3 file or a rosbag2 bag directory')
    inf.add_argument('--remap', nargs='*', default=[], metavar='FROM:=TO',
                     help='topic remaps, as replay takes them')
    inf.set_defaults(func=cmd_info)


def cmd_demo(args):
    from yaw_predictor.apps.demo import run_demo
    outputs = Outputs(args.force)
    outputs.directory(args.output, '-o', ('nodes.log',))
    outputs.directory(Path(args.output) / 'report', '-o', REPORT_FILES)
    outputs.clear()
    status, _, _ = run_demo(out_dir=args.output, rate=args.rate, short=args.short,
                            quiet=args.quiet)
    return status


def _add_simulate_replay(sub):
    sm = sub.add_parser('simulate', help='simulate a reference flight to MCAP (node inputs '
                        'plus the true yaw_measured)')
    sm.add_argument('case', nargs='?', help='case YAML (default: the embedded case); its '
                    'optional simulation: section sets rates, noise, bias, dropouts, seed')
    sm.add_argument('-o', '--output', default='out/flight.mcap', help='MCAP to write '
                    '(default: %(default)s)')
    sm.add_argument('--seed', type=_seed, help='override the random seed (>= 0)')
    sm.add_argument('--truth', choices=('forced', 'free', 'rocketpy'),
                    help="the true yaw (default: the case's simulation.truth, else forced): "
                    'the forced Eq. 3 integrated numerically, Eq. 3 alone, or a RocketPy '
                    '6-DOF of the case built from its vehicle file (the RocketPy extra)')
    sm.add_argument('-q', '--quiet', action='store_true')
    _add_force(sm)
    sm.set_defaults(func=cmd_simulate)
    rp = sub.add_parser('replay', help='re-run the predictor on a recorded flight and '
                        'compare (offline report, or live playback with /clock)')
    rp.add_argument('flight', help='flight MCAP (ours or a foreign rosbag2 MCAP)')
    rp.add_argument('--report', metavar='DIR', help='offline: write DIR/metrics.json, '
                    'DIR/report.md with plots, DIR/predictions.mcap')
    rp.add_argument('--vehicle', help='vehicle YAML (default: the embedded vehicle)')
    rp.add_argument('--atmosphere', choices=('us76', 'exponential'), default='us76')
    rp.add_argument('--remap', nargs='*', default=[], metavar='FROM:=TO',
                    help='topic remaps, e.g. /imu/roll:=/roll_rate')
    rp.add_argument('--fit-window', type=_positive, default=2.0, metavar='SECONDS',
                    help='fit the mode amplitudes to the measured yaw in the first SECONDS '
                    'after it appears, then predict (default: %(default)s)')
    rp.add_argument('--initial-yaw-deg', type=_finite, default=2.0,
                    help='initial disturbance when the flight has no yaw_measured')
    rp.add_argument('--gravity-damping', action=argparse.BooleanOptionalAction,
                    default=True,
                    help="gravity's share of V'/V in Eq. 3's damping (default on, as "
                    "theory.gravity_damping; --no-gravity-damping: the paper's Eq. 3)")
    rp.add_argument('--path-curvature', action=argparse.BooleanOptionalAction, default=True,
                    help="with gravity's damping, the path's curvature as a forcing of "
                    'Eq. 3 (docs/curvature.md; default on, as the node; '
                    '--no-path-curvature: the free motion alone)')
    rp.add_argument('--bound-confidence', type=_probability, default=0.95, metavar='P',
                    help='confidence of the bounds beside the nominal ones (default: '
                    '%(default)s; docs/confidence.md)')
    rp.add_argument('--model-error', type=_model_error, default=None, metavar='REL',
                    help="the model's relative 1-sigma against real coasts (default: the "
                    '6-DOF calibration of docs/confidence.md)')
    rp.add_argument('--live', action='store_true', help='publish the recorded inputs with '
                    '/clock for a running node (use_sim_time:=true)')
    rp.add_argument('--rate', type=_positive, default=1.0, help='live playback rate factor')
    rp.add_argument('-q', '--quiet', action='store_true')
    _add_force(rp)
    rp.set_defaults(func=cmd_replay)
    idp = sub.add_parser('identify', help='fit D, M, T (and mode amplitudes) of the WKB '
                         "motion to a recorded flight's measured yaw or IMU")
    idp.add_argument('flight', help='flight MCAP with yaw_measured, or an Imu on roll_rate')
    idp.add_argument('--source', default='auto',
                     choices=('auto', 'yaw_measured', 'imu', 'rates', 'accelerations'),
                     help='what to fit: yaw_measured, or the IMU (imu: its rates and '
                     'accelerations, weighted by their noise estimated from the readings); '
                     'auto: yaw_measured where the flight has it, else imu')
    idp.add_argument('--vehicle', help='prior vehicle YAML (default: the embedded vehicle)')
    idp.add_argument('--fit', default='D,M,T', help='parameters to fit, a subset of D,M,T '
                     '(default: %(default)s)')
    idp.add_argument('--window', metavar='T0:T1', help='fit only this window, s after the '
                     'first sample')
    idp.add_argument('--gravity', choices=('none', 'inverse-square'),
                     default='inverse-square',
                     help="gravity's share of V'/V in the damping, as the theory's default "
                     "gravity_damping (none: the paper's Eq. 3)")
    idp.add_argument('--no-path-curvature', dest='path_curvature', action='store_false',
                     help='fit the free motion alone, without the forced response to the '
                     "path's curvature (with --gravity none it is off)")
    idp.add_argument('--remap', nargs='*', default=[], metavar='FROM:=TO')
    idp.add_argument('-o', '--output', default='out/identify', help='directory for '
                     'vehicle_identified.yaml, identify.json, identify.png')
    idp.add_argument('-q', '--quiet', action='store_true')
    _add_force(idp)
    idp.set_defaults(func=cmd_identify)
    dm = sub.add_parser('demo', help='the embedded default end to end: node + simulator '
                        'over DDS, live view, recording, replay report')
    dm.add_argument('-o', '--output', default='out/demo', help='directory for the '
                    'recording and the report (default: %(default)s)')
    dm.add_argument('--rate', type=_positive, default=5.0, help='sim seconds per wall second '
                    '(default: %(default)s)')
    dm.add_argument('--short', action='store_true', help='a shorter flight (to 50 km, '
                    'lighter rates), as CI runs it')
    dm.add_argument('-q', '--quiet', action='store_true')
    _add_force(dm)
    dm.set_defaults(func=cmd_demo)


# --- dispersion (issue 17) ---------------------------------------------------------

DISPERSION_FILES = ('summary.json', 'samples.csv', 'peak_yaw.png', 'tornado.png')


def _samples(text):
    try:
        v = int(text)
    except ValueError:
        v = 0
    if v < 1:
        raise argparse.ArgumentTypeError(f'expected a positive integer, got {text!r}')
    return v


def _add_dispersion(sub):
    dp = sub.add_parser('dispersion', help="Monte Carlo over the case's dispersion: section "
                        '(quantiles, P(peak > limit), sensitivity; summary.json, CSV, PNG)')
    dp.add_argument('case', nargs='?', help='case YAML with a dispersion: section (default: '
                    'the embedded case, which has one)')
    dp.add_argument('--samples', type=_samples, required=True, metavar='N')
    dp.add_argument('--seed', type=_seed, default=0, help='random seed (default: 0); the '
                    'same seed gives the same summary.json with or without --scheduler')
    dp.add_argument('-o', '--output', required=True, metavar='DIR')
    dp.add_argument('--scheduler', metavar='ADDRESS', help='Dask scheduler, e.g. '
                    'tcp://HOST:8786: the chunks run on its workers (default: here)')
    dp.add_argument('--limit-deg', type=_positive, metavar='X', help='yaw limit: '
                    'P(peak > X deg) with its 95 %% interval')
    dp.add_argument('--no-plots', action='store_true', help='no PNGs')
    dp.add_argument('-q', '--quiet', action='store_true', help='no progress or summary')
    _add_force(dp)
    dp.set_defaults(func=cmd_dispersion)


def cmd_dispersion(args):
    from yaw_predictor.analysis import dispersion as disp
    from yaw_predictor.flight.case import default_case_path, load_case
    from yaw_predictor.apps.progress import stderr_progress

    case = load_case(Path(args.case) if args.case else default_case_path())
    disp.parse_spec(case)
    names = DISPERSION_FILES if not args.no_plots else DISPERSION_FILES[:2]
    outputs = Outputs(args.force)
    out = outputs.directory(args.output, '-o', names)
    job, draws = disp.make_job(case, args.samples, args.seed)
    outputs.clear()
    progress = None if args.quiet else stderr_progress('yaw-predictor dispersion')
    res = disp.run_job(job, draws, scheduler=args.scheduler, limit_deg=args.limit_deg,
                       progress=progress)
    out.mkdir(parents=True, exist_ok=True)
    written = _write_dispersion(res, out, plots=not args.no_plots)
    if not args.quiet:
        for line in _dispersion_lines(res):
            print(line)
        print('wrote ' + ', '.join(str(p) for p in written))
    return 0


def _write_dispersion(res, out_dir, plots=True):
    """Write summary.json, samples.csv and (plots) peak_yaw.png, tornado.png; their paths."""
    from yaw_predictor.analysis.dispersion import sample_columns
    from yaw_predictor.io.dispersion_files import write_samples_csv, write_summary

    out = Path(out_dir)
    written = [out / 'summary.json', out / 'samples.csv']
    write_summary(written[0], res.summary)
    write_samples_csv(written[1], *sample_columns(res.job, res.draws, res.columns))
    if plots:
        from yaw_predictor.plotting.dispersion import plot_peak_distribution, plot_tornado
        s = res.summary
        n = res.job.samples
        written.append(plot_peak_distribution(
            res.columns['peak_yaw_rad'], out / 'peak_yaw.png', s.get('limit_deg'),
            title=f'Peak yaw over {n} dispersed coasts (seed {res.job.seed})'))
        written.append(plot_tornado(
            s['sensitivity_peak_deciles_rad'], s['peak_yaw_rad']['p50'] or 0.0,
            out / 'tornado.png', s['sensitivity_rank_correlation'], s['sensitivity']))
    return written


def _dispersion_lines(res):
    """Return a few lines for people: the peak quantiles, P(exceed), trust, what drives it."""
    s = res.summary
    n = res.job.samples
    pts = n * res.job.points
    q = s['peak_yaw_deg']
    lines = [f'yaw-predictor dispersion: {n} samples x {res.job.points} points '
             f'({s["path"]}) in {res.seconds:.2f} s ({1e9 * res.seconds / pts:.0f} ns a '
             'point)',
             'peak yaw upper bound where the theory holds, deg: ' + ', '.join(
                 f'{k} {v:.4g}' for k, v in q.items() if v is not None)]
    c = s['critical_altitude_m']
    if c['p50'] is not None:
        lines.append(f'critical altitude at {100 * s["critical_fraction"]:.1f} % of the '
                     f'samples, km: p05 {c["p05"] / 1e3:.2f}, p50 {c["p50"] / 1e3:.2f}, '
                     f'p95 {c["p95"] / 1e3:.2f}')
    if 'p_exceed' in s:
        lo, hi = s['p_exceed_ci']
        lines.append(f'P(peak > {s["limit_deg"]:g} deg) = {s["p_exceed"]:.4g} '
                     f'(95 % interval {lo:.4g} to {hi:.4g}); over the whole coast, beyond '
                     f'the theory included: {s["p_exceed_all"]:.4g}')
    b = s['beyond_theory_altitude_m']
    lines.append(f'the peak lies beyond the linear theory in '
                 f'{100 * s["beyond_theory_fraction"]:.1f} % of the samples'
                 + (f'; the theory stops from {b["p50"] / 1e3:.1f} km (median)'
                    if b['p50'] is not None else ''))
    lines.append(f'approximation not trusted (wkb_delta_max > {s["trust_limit"]:g}) at the '
                 f'peak in {100 * s["untrusted_fraction"]:.1f} % of the samples (somewhere on '
                 f'the path in {100 * s["untrusted_anywhere_fraction"]:.1f} %)')
    top = list(s['sensitivity'].items())[:3]
    lines.append('the peak is driven by: ' + ', '.join(f'{k} ({100 * v:.1f} %)'
                                                       for k, v in top))
    return lines


def _one_line(text):
    return ' '.join(str(text).split())


def main(argv=None):
    """Run one command; return its exit status (0, 1 failure, 2 bad input, 130 ^C)."""
    try:
        args = build_parser().parse_args(argv)
        return args.func(args)
    except InputError as e:
        print(f'yaw-predictor: error: {_one_line(e)}', file=sys.stderr)
        return EXIT_BAD_INPUT
    except KeyboardInterrupt:
        return 130
    except SystemExit as e:    # --help
        return e.code
    except Exception as e:
        if os.environ.get('YAW_PREDICTOR_TRACEBACK'):
            import traceback
            traceback.print_exc()
        print(f'yaw-predictor: failed: {type(e).__name__}: {_one_line(e)} '
              '(YAW_PREDICTOR_TRACEBACK=1 shows where)', file=sys.stderr)
        return EXIT_FAILURE


if __name__ == '__main__':
    sys.exit(main())
