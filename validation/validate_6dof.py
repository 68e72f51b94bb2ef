# Copyright 2026 The yaw_predictor authors
# SPDX-License-Identifier: Apache-2.0
"""
Stone's WKB theory against the RocketPy 6-DOF simulator (`make validate-6dof`).

For each case in validation/cases/: fly it in RocketPy from its disturbed burnout
state, convert the rocket to a vehicle mapping and the flight to the node's input
topics (yaw_predictor.analysis.sixdof.rocketpy_io), evaluate the WKB motion along the flown
path with its two mode amplitudes fitted to the first --fit-window seconds of the
6-DOF yaw, and score the prediction against the 6-DOF total angle of attack. Three
theory variants are scored: the paper's Eq. 3; Eq. 3 with gravity's share of V'/V in
the damping (theory.gravity_damping); and the product's default, gravity's damping
and the path's curvature as a forcing (docs/curvature.md, compare.fit_forced).
The same flight is also re-predicted by replay's offline pipeline
(replay.offline.predict_flight, the code behind `yaw-predictor replay`) and scored by
its own metrics; with --mcap-dir it is written as a flight MCAP with the node's input
topics, next to the converted vehicle file, for `yaw-predictor replay`.

Identification (yaw_predictor.analysis.identify): from the 6-DOF yaw with white noise added
(IDENTIFY_NOISE), starting from a deliberately wrong prior (CM_alpha x 0.8, pitch
damping x 1.5, CMp_alpha = 3), D, M and T are fitted and compared with the converted
vehicle's, which are RocketPy's own equivalent values.

Bounds at a confidence p (prediction.confidence): replay's band and the band on this
script's fit are scored beside the nominal bounds; the model error m they use is
calibrated here as the rms of ln(peak / upper) over the 6-DOF peaks after the fit window,
pooled over the cases, and checked leave-one-case-out (each case's band with m from the
others; docs/confidence.md).

Writes docs/img/sixdof_<case>.png (and sixdof_identify_<case>.png, sixdof_confidence.png),
prints Markdown tables of the figures, and with --model-error FILE the per-case scores
and the model error's statistics (the measured peaks over the predicted upper bound) as
JSON.

Usage: python validation/validate_6dof.py [--cases A.yaml ...] [--no-plots]
       [--no-gravity] [--fit-window 1.5] [--vehicle-dir DIR] [--mcap-dir DIR]
       [--json FILE] [--model-error FILE] [--no-identify]
"""

import argparse
import copy
import json
import math
from pathlib import Path
import re
import sys
import time

import numpy as np
from scipy.signal import find_peaks

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
sys.path.insert(0, str(ROOT))

from yaw_predictor.analysis.sixdof import compare as cmp  # noqa: E402
from yaw_predictor.analysis.sixdof.cases import load_sixdof_case, run_case  # noqa: E402
from yaw_predictor.analysis.sixdof.rocketpy_io import (  # noqa: E402
    EnvironmentAtmosphere, flight_from_rocketpy, flight_states, vehicle_mapping_from_rocket,
    yaw_at_nodes)
from yaw_predictor.flight.vehicle import vehicle_from_mapping  # noqa: E402

IDENTIFY_NOISE = 1e-4      # rad (0.006 deg) per axis, added to the 6-DOF yaw
IDENTIFY_WINDOWS = ((0.0, 15.0), None)   # s after burnout; None: the whole record
VARIANTS = (('eq3', 'Eq. 3 (paper)'), ('eq3_gravity', "Eq. 3 + gravity's damping"),
            ('default', 'default (+ path curvature)'))


def beat_window(c, r, cycles=1.5, lo=0.3, hi=12.0):
    """Window length (s) of `cycles` periods of the predicted beat, for modal_analysis."""
    beat = np.abs(r.nutation_rate - r.precession_rate) * c.speed

    def length(tc):
        i = min(int(np.searchsorted(c.time, tc)), len(c.time) - 1)
        return float(np.clip(cycles * 2 * math.pi / max(beat[i], 1e-9), lo, hi))
    return length


def peak_statistics(c, r, xi, after):
    """
    Return the model error at the 6-DOF's local peaks after `after` (s): peak / upper.

    Returns the figures the confidence bounds calibrate on (prediction.confidence): the
    log-ratio's mean and standard deviation, its quantiles, and the factor on the
    upper bound that would cover 95 % of the peaks; and the peaks themselves (time,
    altitude, ratio, the running max of |delta|) for fits against altitude or delta.
    """
    mag = np.abs(xi)
    peaks, _ = find_peaks(mag)
    peaks = peaks[c.time[peaks] >= after]
    if not len(peaks):
        return {}
    q = mag[peaks] / r.upper[peaks]
    lq = np.log(q)
    return {'model_error': {
        'peaks': int(len(peaks)),
        'log_ratio_mean': float(np.mean(lq)), 'log_ratio_std': float(np.std(lq)),
        'ratio_p50': float(np.median(q)), 'ratio_p95': float(np.percentile(q, 95)),
        'ratio_max': float(np.max(q)),
        'upper_factor_for_95pc': float(max(np.percentile(q, 95), 1.0)),
        'samples': {'time_s': c.time[peaks].round(4).tolist(),
                    'altitude_m': c.altitude[peaks].round(1).tolist(),
                    'peak_over_upper': q.round(5).tolist(),
                    'wkb_delta_max': r.delta_max[peaks].round(6).tolist()}}}


def analyse(case_path, fit_window, gravity_off=False, with_identify=True):
    case = load_sixdof_case(case_path)
    if gravity_off:
        case.data.setdefault('environment', {})['gravity'] = 0.0
        case.name += '_no_gravity'
    t0 = time.perf_counter()
    flight, rocket, env = run_case(case)
    run_s = time.perf_counter() - t0
    mapping = vehicle_mapping_from_rocket(rocket, name=case.name)
    vehicle = vehicle_from_mapping(mapping, source=case.name)
    sim = flight_from_rocketpy(flight)
    # Checks of the conversion against RocketPy's own outputs.
    st = flight_states(flight)
    _, aoa = yaw_at_nodes(st)
    rp_aoa = np.radians(np.asarray(flight.angle_of_attack.y_array, dtype=float))
    n = min(len(aoa), len(rp_aoa))
    checks = {
        'rocketpy_run_s': run_s,
        'aoa_vs_rocketpy_max_deg': float(np.degrees(np.max(np.abs(aoa[:n] - rp_aoa[:n])))),
        'quaternion_norm_drift': float(np.max(np.abs(st['quaternion_norm'] - 1))),
        'altitude_range_m': (float(st['position'][0, 2]), float(st['position'][-1, 2])),
    }
    atm = EnvironmentAtmosphere(env)
    base = cmp.path_coefficients(sim, vehicle, atm)
    # The product's gravity's damping (inverse-square g; RocketPy flies a constant g).
    grav = cmp.path_coefficients(sim, vehicle, atm, gravity='inverse-square')
    xi = cmp.measured_yaw(sim)
    t = base.time
    window = (t > 0.0) & (t <= fit_window)
    results = {}
    from yaw_predictor.analysis.replay.offline import flight_metrics, predict_flight
    for key, _ in VARIANTS:
        c = base if key == 'eq3' else grav
        forced = None
        if key == 'default':
            fit, forced = cmp.fit_forced(c, xi, window, vehicle)
        else:
            fit = cmp.fit_wkb(c, xi, window)
        r = fit.result
        after = 2 * math.pi / abs(r.nutation_rate[fit.fit_index] * c.speed[fit.fit_index])
        length = beat_window(c, r)
        modal = cmp.modal_analysis(t, xi, length)
        modal_wkb = cmp.modal_analysis(t, r.xi, length)
        m = cmp.compare(c, fit, xi, after, modal, modal_wkb)
        exact = cmp.exact_linear(c, fit, None if forced is None else forced.forcing)
        score = t >= after
        m['exact_vs_6dof_rel'] = float(np.sqrt(np.mean(np.abs(exact - xi)[score] ** 2)
                                               / np.mean(np.abs(xi[score]) ** 2)))
        m['wkb_vs_exact_rel'] = float(np.sqrt(np.mean(np.abs(exact - r.xi)[score] ** 2)
                                              / np.mean(np.abs(exact[score]) ** 2)))
        m['scored_from_s'] = after
        # The product's own replay path (yaw-predictor replay), with the matching damping:
        # the gravity variant through the core option (inverse-square g).
        pred = predict_flight(sim.series, vehicle, atm, fit_window=fit_window,
                              gravity_damping=key != 'eq3', path_curvature=key == 'default')
        rm = flight_metrics(sim.series, pred)
        m['replay_coverage'] = rm['coverage']
        m['replay_ratio_median'] = rm['upper_bound_ratio_median']
        m.update(confidence_scores(rm, ''))
        m.update(peak_statistics(c, r, xi, after))
        # The calibration sample of the model error: the peaks after the fit window only.
        m['model_error_after_fit'] = peak_statistics(
            c, r, xi, max(after, float(t[window].max()))).get('model_error')
        m.update(fit_band_scores(c, r, xi, max(after, float(t[window].max()))))
        if forced is not None:
            m['forced_flagged_samples'] = int(forced.flag.sum())
            m['forced_peak_deg'] = float(np.degrees(np.max(forced.envelope)))
        results[key] = {'c': c, 'fit': fit, 'modal': modal, 'modal_wkb': modal_wkb,
                        'metrics': m, 'exact': exact, 'replay': rm, 'forced': forced,
                        'pred': pred}
    replay_metrics = {key: res['replay'] for key, res in results.items()}
    gravity = float(case.data.get('environment', {}).get('gravity', 9.80665))
    ident = identify_case(sim, mapping, vehicle, atm, gravity) if with_identify else []
    return {'case': case, 'mapping': mapping, 'vehicle': vehicle, 'sim': sim, 'xi': xi,
            'checks': checks, 'results': results, 'replay': replay_metrics,
            'identify': ident}


def confidence_scores(rm, suffix):
    """Return replay's figures of the bounds at p (flight_metrics), named for the tables."""
    return {f'conf_coverage{suffix}': rm['coverage_confidence'],
            f'conf_ratio_median{suffix}': rm['upper_bound_ratio_median_confidence'],
            f'conf_peaks_below{suffix}': rm['peaks_below_upper_confidence']}


def fit_band_scores(c, r, xi, after):
    """
    Score the bounds at p on this script's own fit (Eq. 28's delta and m; no fit variance).

    The 6-DOF yaw has no noise: the fit's residual is the model's error, which m
    carries, so (a) is left out. Scored on the samples and local peaks after `after`.
    """
    from yaw_predictor.prediction import confidence
    lo_p, up_p = confidence.combine(r.upper, r.lower, r.delta_max)
    mag = np.abs(xi)
    score = c.time >= after
    peaks, _ = find_peaks(mag)
    peaks = peaks[score[peaks]]
    inside = (mag >= lo_p) & (mag <= up_p)
    return {'fit_conf_coverage': float(np.mean(inside[score])),
            'fit_conf_ratio_median': float(np.median(up_p[peaks] / mag[peaks])),
            'fit_conf_peaks_below': float(np.mean(mag[peaks] <= up_p[peaks]))}


def calibrated_model_error(outs, key='default', leave_out=None):
    """
    Return (m, peaks): the model error of prediction.confidence from the 6-DOF peaks.

    m = the rms of ln(peak / upper) over the peaks after the fit window (bias and
    scatter together), pooled over the cases but `leave_out` (a case name).
    """
    lq = np.log(np.concatenate([
        o['results'][key]['metrics']['model_error_after_fit']['samples']['peak_over_upper']
        for o in outs if o['case'].name != leave_out
        and o['results'][key]['metrics']['model_error_after_fit']]))
    return float(np.sqrt(np.mean(lq ** 2))), int(len(lq))


def leave_one_out(outs, key='default'):
    """
    Score each case's bounds at p with m calibrated on the other cases only.

    The converted vehicles have no `uncertainty:` block, so the band is re-combined from
    the same replay prediction (its fit's variance, Eq. 28's delta) with the other m.
    """
    from yaw_predictor.analysis.replay.offline import flight_metrics
    from yaw_predictor.prediction import confidence

    def no_rerun(vehicle):
        raise RuntimeError('a converted vehicle has no uncertainty block')
    for o in outs:
        m_loo, n = calibrated_model_error(outs, key, leave_out=o['case'].name)
        res = o['results'][key]
        pred = copy.copy(res['pred'])
        pred.lower_conf, pred.upper_conf, pred.peak_ahead_conf = confidence.flight_bounds(
            pred, no_rerun, pred.bound_confidence, m_loo)
        met = res['metrics']
        met['model_error_loo'] = m_loo
        met['model_error_loo_peaks'] = n
        met.update(confidence_scores(flight_metrics(o['sim'].series, pred), '_loo'))


def wrong_prior(mapping):
    """Return the converted vehicle mapping with CM_alpha x 0.8, damping x 1.5, Magnus."""
    m = copy.deepcopy(mapping)
    for key, factor in (('CM_alpha', 0.8), ('CMq_plus_CMalphadot', 1.5)):
        m['aero'][key]['value'] = [factor * v for v in m['aero'][key]['value']]
    m['aero']['CMp_alpha'] = 3.0
    return m


def identify_case(sim, mapping, vehicle, atm, gravity):
    """
    Identify D, M, T from the noisy 6-DOF yaw, starting from a wrong prior.

    A record identify refuses (IdentifyError: e.g. a disturbance damped out within a
    second or two) is kept as a row with its reason, not a crash.
    """
    from yaw_predictor.analysis.identify import identify, IdentifyError
    from yaw_predictor.flight.simulation import SimulatedFlight
    from yaw_predictor.io.series import TopicSeries

    y = sim.series['yaw_measured']
    rng = np.random.default_rng(6)
    series = dict(sim.series)
    series['yaw_measured'] = TopicSeries(
        time=y.time, values=y.values + IDENTIFY_NOISE * rng.standard_normal(y.values.shape))
    noisy = SimulatedFlight(series=series, config=sim.config, duration_s=sim.duration_s,
                            truth_time=sim.truth_time, truth_xi=sim.truth_xi)
    prior = vehicle_from_mapping(wrong_prior(mapping))
    out = []
    for g in (None, gravity):
        for window in IDENTIFY_WINDOWS:
            try:
                res = identify(noisy, prior, atmosphere=atm, gravity=g, window=window)
            except IdentifyError as e:
                out.append({'gravity': g, 'window': window, 'error': str(e)})
                continue
            ref = vehicle.parameters(res.reference_mach, 0.0, 1.0)
            truth = {'D': float(ref.D), 'M': float(ref.M), 'T': float(ref.T)}
            out.append({'gravity': g, 'window': window, 'result': res, 'truth': truth})
    return out


def identify_table(outs):
    lines = ['| case | gravity term | window (s) | Mach ref | D fit / RocketPy | '
             'M fit / RocketPy | T fit / RocketPy | prior / RocketPy (D, M, T) | '
             'residual / noise |', '|' + '---|' * 9]
    for o in outs:
        for row in o['identify']:
            win = 'all' if row['window'] is None else f'{row["window"][0]:g}-{row["window"][1]:g}'
            if 'error' in row:
                lines.append(f'| {o["case"].name} | {"yes" if row["gravity"] else "no"} | '
                             f'{win} | refused: {row["error"]} |')
                continue
            r, tr = row['result'], row['truth']
            cells = [f'{r.values[n] / tr[n]:.5f} +- {r.sigma[n] / abs(tr[n]):.1g}'
                     for n in ('D', 'M', 'T')]
            prior = ', '.join(f'{r.prior[n] / tr[n]:.2f}' for n in ('D', 'M', 'T'))
            lines.append(f'| {o["case"].name} | {"yes" if row["gravity"] else "no"} | {win} | '
                         f'{r.reference_mach:.2f} | ' + ' | '.join(cells) + f' | {prior} | '
                         f'{r.residual_rms / (math.sqrt(2) * r.noise_rms):.1f} |')
    return '\n'.join(lines)


def table(outs):
    rows = [
        ('RocketPy run (s)', lambda o, m: f'{o["checks"]["rocketpy_run_s"]:.1f}'),
        ('coverage, strict', lambda o, m: f'{m["coverage"]:.1%}'),
        ('coverage, bounds +-5 %', lambda o, m: f'{m["coverage_tol"]:.1%}'),
        ('upper / local peak, median', lambda o, m: f'{m["peak_ratio_median"]:.3f}'),
        ('upper / local peak, 5-95 %',
         lambda o, m: f'{m["peak_ratio_p05"]:.3f}-{m["peak_ratio_p95"]:.3f}'),
        ('WKB motion vs 6-DOF, rms rel.', lambda o, m: f'{m["motion_error_rel"]:.1%}'),
        ('exact Eq. 3 vs 6-DOF, rms rel.', lambda o, m: f'{m["exact_vs_6dof_rel"]:.1%}'),
        ('WKB vs exact Eq. 3, rms rel.', lambda o, m: f'{m["wkb_vs_exact_rel"]:.1%}'),
        ('nutation freq. vs Eq. 42, median', lambda o, m:
         f'{m["nutation_freq_error_median"]:.2%}'),
        ('precession freq. vs Eq. 42, median', lambda o, m:
         f'{m["precession_freq_error_median"]:.2%}'),
        ('nutation freq., same estimator', lambda o, m:
         f'{m["nutation_freq_error_same_estimator"]:.2%}'),
        ('precession freq., same estimator', lambda o, m:
         f'{m["precession_freq_error_same_estimator"]:.2%}'),
        ('nutation amp. 6-DOF/WKB, median', lambda o, m:
         f'{m["nutation_amp_ratio_median"]:.3f}'),
        ('precession amp. 6-DOF/WKB, median', lambda o, m:
         f'{m["precession_amp_ratio_median"]:.3f}'),
        ('WKB max |delta|', lambda o, m: f'{m["delta_max"]:.3g}'),
        ('peak / upper: median, 95 %, max', lambda o, m:
         f'{m["model_error"]["ratio_p50"]:.3f}, {m["model_error"]["ratio_p95"]:.3f}, '
         f'{m["model_error"]["ratio_max"]:.3f}' if 'model_error' in m else '-'),
        ('replay (offline): coverage', lambda o, m: f'{m["replay_coverage"]:.1%}'),
        ('replay (offline): upper / peak, median',
         lambda o, m: f'{m["replay_ratio_median"]:.3f}'),
        ('replay at p: coverage', lambda o, m: f'{m["conf_coverage"]:.1%}'),
        ('replay at p: upper_p / peak, median', lambda o, m: f'{m["conf_ratio_median"]:.3f}'),
        ('replay at p: peaks <= upper_p', lambda o, m: f'{m["conf_peaks_below"]:.1%}'),
    ]
    cols = [(o, key) for o in outs for key, _ in VARIANTS]
    return markdown(rows, cols)


def confidence_table(outs, key='default'):
    """Tabulate the default configuration's nominal bounds and bounds at p (Markdown)."""
    after = [o['results'][key]['metrics']['model_error_after_fit'] for o in outs]
    rows = [
        ('nominal (6-DOF fit): coverage', lambda o, m: f'{m["coverage"]:.1%}'),
        ('nominal (6-DOF fit): upper / peak, median',
         lambda o, m: f'{m["peak_ratio_median"]:.3f}'),
        ('nominal (replay): coverage', lambda o, m: f'{m["replay_coverage"]:.1%}'),
        ('nominal (replay): upper / peak, median',
         lambda o, m: f'{m["replay_ratio_median"]:.3f}'),
        ('at p on the 6-DOF fit: coverage', lambda o, m: f'{m["fit_conf_coverage"]:.1%}'),
        ('at p on the 6-DOF fit: upper_p / peak, median',
         lambda o, m: f'{m["fit_conf_ratio_median"]:.3f}'),
        ('at p on the 6-DOF fit: peaks <= upper_p',
         lambda o, m: f'{m["fit_conf_peaks_below"]:.1%}'),
        ('at p (replay), m default: coverage', lambda o, m: f'{m["conf_coverage"]:.1%}'),
        ('at p (replay), m default: upper_p / peak, median',
         lambda o, m: f'{m["conf_ratio_median"]:.3f}'),
        ('at p (replay), m default: peaks <= upper_p',
         lambda o, m: f'{m["conf_peaks_below"]:.1%}'),
        ('m calibrated on the other cases', lambda o, m: f'{m["model_error_loo"]:.4f} '
         f'({m["model_error_loo_peaks"]} peaks)'),
        ('at p (replay), m of the others: coverage', lambda o, m: f'{m["conf_coverage_loo"]:.1%}'),
        ('at p (replay), m of the others: upper_p / peak, median',
         lambda o, m: f'{m["conf_ratio_median_loo"]:.3f}'),
        ('at p (replay), m of the others: peaks <= upper_p',
         lambda o, m: f'{m["conf_peaks_below_loo"]:.1%}'),
        ('peaks after the fit window', lambda o, m: f'{m["model_error_after_fit"]["peaks"]}'),
        ('ln(peak / upper) after the fit window: mean, sd', lambda o, m:
         f'{m["model_error_after_fit"]["log_ratio_mean"]:+.4f}, '
         f'{m["model_error_after_fit"]["log_ratio_std"]:.4f}'),
        ('WKB max |delta| (Eq. 28, running)', lambda o, m: f'{m["delta_max"]:.3g}'),
    ]
    assert all(after)
    return markdown(rows, [(o, key) for o in outs])


def markdown(rows, cols):
    """Rows (name, fmt(out, metrics)) over columns (out, variant) as a Markdown table."""
    head = '| | ' + ' | '.join(f'{o["case"].name}: {dict(VARIANTS)[k]}' for o, k in cols) + ' |'
    lines = [head, '|' + '---|' * (len(cols) + 1)]
    for name, fmt in rows:
        cells = [fmt(o, o['results'][k]['metrics']) for o, k in cols]
        lines.append(f'| {name} | ' + ' | '.join(cells) + ' |')
    return '\n'.join(lines)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[1])
    ap.add_argument('--cases', nargs='*', type=Path,
                    default=sorted((HERE / 'cases').glob('*.yaml')))
    ap.add_argument('--fit-window', type=float, default=1.5,
                    help='seconds after the disturbance used to fit K0, K1')
    ap.add_argument('--no-plots', action='store_true')
    ap.add_argument('--no-gravity', action='store_true',
                    help="fly with gravity 0 (Stone's assumption) to isolate its effect")
    ap.add_argument('--img-dir', type=Path, default=ROOT / 'docs' / 'img')
    ap.add_argument('--vehicle-dir', type=Path, default=None,
                    help='also write each converted vehicle mapping here as YAML')
    ap.add_argument('--mcap-dir', type=Path, default=None,
                    help='also write each flight as an MCAP of the node inputs (for replay)')
    ap.add_argument('--json', type=Path, default=None, help='write the figures as JSON')
    ap.add_argument('--model-error', type=Path, default=None,
                    help='write the per-case scores and model-error statistics as JSON')
    ap.add_argument('--no-identify', action='store_true', help='skip the identification')
    args = ap.parse_args(argv)
    outs = []
    for path in args.cases:
        out = analyse(path, args.fit_window, gravity_off=args.no_gravity,
                      with_identify=not args.no_identify)
        outs.append(out)
        ck = out['checks']
        print(f'{out["case"].name}: RocketPy {ck["rocketpy_run_s"]:.1f} s, altitude '
              f'{ck["altitude_range_m"][0]:.0f}-{ck["altitude_range_m"][1]:.0f} m, total AoA '
              f'vs RocketPy\'s angle_of_attack max {ck["aoa_vs_rocketpy_max_deg"]:.1e} deg, '
              f'|q|-1 max {ck["quaternion_norm_drift"]:.1e}', flush=True)
        for folder in (args.vehicle_dir, args.mcap_dir):
            if folder:
                import yaml
                folder.mkdir(parents=True, exist_ok=True)
                with open(folder / f'{out["case"].name}_vehicle.yaml', 'w') as f:
                    yaml.safe_dump(out['mapping'], f, sort_keys=False)
        if args.mcap_dir:
            from yaw_predictor.io.flight_io import write_flight
            mcap = write_flight(out['sim'], args.mcap_dir / f'{out["case"].name}.mcap')
            print(f'  wrote {mcap}')
        if not args.no_plots:
            args.img_dir.mkdir(parents=True, exist_ok=True)
            from yaw_predictor.plotting.identify import plot_identify
            from yaw_predictor.plotting.sixdof import plot_sixdof_case
            png = args.img_dir / f'sixdof_{out["case"].name}.png'
            plot_sixdof_case(out, png)
            written = [png]
            if len(out['identify']) > 2 and 'result' in out['identify'][2]:
                ident = args.img_dir / f'sixdof_identify_{out["case"].name}.png'
                plot_identify(out['identify'][2]['result'], ident)
                written.append(ident)
            for p in written:
                print(f'  wrote {p.relative_to(ROOT) if p.is_relative_to(ROOT) else p} '
                      f'({p.stat().st_size / 1024:.0f} kB)')
    leave_one_out(outs)
    if not args.no_plots:
        from yaw_predictor.plotting.sixdof import plot_confidence_band
        png = args.img_dir / 'sixdof_confidence.png'
        plot_confidence_band(outs, png)
        print(f'wrote {png.relative_to(ROOT) if png.is_relative_to(ROOT) else png}')
    m_all, n_all = calibrated_model_error(outs)
    print()
    print(table(outs))
    print()
    from yaw_predictor.prediction.confidence import MODEL_ERROR
    print(f'model error m (rms of ln(peak / upper) after the fit window, default '
          f'configuration, {n_all} peaks of {len(outs)} cases): {m_all:.4f}; the bounds '
          f'at p below use MODEL_ERROR = {MODEL_ERROR:g}')
    print()
    print(confidence_table(outs))
    if not args.no_identify:
        print()
        print(identify_table(outs))
    if args.json:
        data = {o['case'].name: {
            'checks': o['checks'], 'replay': o['replay'],
            'identify': [{'gravity': row['gravity'], 'window': row['window'],
                          'error': row['error']} if 'error' in row else
                         {'gravity': row['gravity'], 'window': row['window'],
                          'truth': row['truth'], **row['result'].summary()}
                         for row in o['identify']],
            **{k: o['results'][k]['metrics'] for k, _ in VARIANTS}} for o in outs}
        args.json.write_text(json.dumps(data, indent=1))
    if args.model_error:
        write_model_error(outs, args.model_error, args.fit_window)
    return 0


def write_model_error(outs, path, fit_window):
    """Write the per-case scores and model-error statistics (module docstring) as JSON."""
    keep = ('coverage', 'coverage_tol', 'peaks', 'peak_ratio_median', 'peak_ratio_p05',
            'peak_ratio_p95', 'motion_error_rel', 'exact_vs_6dof_rel', 'wkb_vs_exact_rel',
            'delta_max', 'replay_coverage', 'replay_ratio_median', 'scored_from_s',
            'forced_flagged_samples', 'forced_peak_deg', 'model_error',
            'model_error_after_fit', 'fit_conf_coverage', 'fit_conf_ratio_median',
            'fit_conf_peaks_below', 'conf_coverage', 'conf_ratio_median', 'conf_peaks_below',
            'model_error_loo', 'model_error_loo_peaks', 'conf_coverage_loo',
            'conf_ratio_median_loo', 'conf_peaks_below_loo')
    cases = {}
    for o in outs:
        cases[o['case'].name] = {
            'description': o['case'].description,
            'altitude_range_m': o['checks']['altitude_range_m'],
            **{k: {n: v for n, v in o['results'][k]['metrics'].items() if n in keep}
               for k, _ in VARIANTS}}
    pooled = {}
    for k, _ in VARIANTS:
        q = np.concatenate([o['results'][k]['metrics']['model_error']['samples']
                            ['peak_over_upper'] for o in outs
                            if 'model_error' in o['results'][k]['metrics']])
        lq = np.log(q)
        pooled[k] = {'peaks': int(len(q)), 'log_ratio_mean': float(np.mean(lq)),
                     'log_ratio_std': float(np.std(lq)), 'ratio_p50': float(np.median(q)),
                     'ratio_p95': float(np.percentile(q, 95)), 'ratio_max': float(q.max())}
        m_all, n_all = calibrated_model_error(outs, k)
        q = np.concatenate([o['results'][k]['metrics']['model_error_after_fit']['samples']
                            ['peak_over_upper'] for o in outs])
        lq = np.log(q)
        pooled[k]['after_fit_window'] = {
            'peaks': n_all, 'log_ratio_mean': float(np.mean(lq)),
            'log_ratio_std': float(np.std(lq)), 'log_ratio_rms': m_all,
            'ratio_p95': float(np.percentile(q, 95)), 'ratio_max': float(q.max())}
    data = {'what': 'RocketPy 6-DOF coasts scored against the WKB bounds fitted over the '
                    f'first {fit_window:g} s (validation/validate_6dof.py); model_error: '
                    'measured local peaks of |xi| over the predicted upper bound',
            'calibration': 'model error m = rms of ln(peak / upper) over the peaks after '
                           'the fit window, pooled over the cases (pooled.<variant>.'
                           'after_fit_window.log_ratio_rms; model_error_loo: the same without '
                           'the case, conf_*_loo: its bounds at p with that m)',
            'variants': dict(VARIANTS), 'pooled': pooled, 'cases': cases}
    path.parent.mkdir(parents=True, exist_ok=True)
    # Numeric lists on one line each: the per-peak samples stay readable and small.
    text = re.sub(r'\[\s+([-+0-9.eE,\s]+?)\s+\]',
                  lambda m: '[' + ' '.join(m.group(1).split()) + ']',
                  json.dumps(data, indent=1))
    path.write_text(text + '\n')
    print(f'wrote {path}')


if __name__ == '__main__':
    sys.exit(main())
