# Copyright 2026 The yaw_predictor authors
# SPDX-License-Identifier: Apache-2.0
"""
Stone's WKB theory against the RocketPy 6-DOF simulator (`make validate-6dof`).

For each case in validation/cases/: fly it in RocketPy from its disturbed burnout
state, convert the rocket to a vehicle mapping and the flight to the node's input
topics (yaw_predictor.analysis.sixdof.rocketpy_io), evaluate the WKB motion along the flown
path with its two mode amplitudes fitted to the first --fit-window seconds of the
6-DOF yaw, and score the prediction against the 6-DOF total angle of attack. Two
theory variants are scored: Eq. 3 as the library implements it, and the same with
gravity's share of V'/V put back into the damping (compare.with_gravity_deceleration).
The same flight is also re-predicted by replay's offline pipeline
(replay.offline.predict_flight, the code behind `yaw-predictor replay`) and scored by
its own metrics; with --mcap-dir it is written as a flight MCAP with the node's input
topics, next to the converted vehicle file, for `yaw-predictor replay`.

Identification (yaw_predictor.analysis.identify): from the 6-DOF yaw with white noise added
(IDENTIFY_NOISE), starting from a deliberately wrong prior (CM_alpha x 0.8, pitch
damping x 1.5, CMp_alpha = 3), D, M and T are fitted and compared with the converted
vehicle's, which are RocketPy's own equivalent values.

Writes docs/img/sixdof_<case>.png (and sixdof_identify_<case>.png) and prints Markdown
tables of the figures.

Usage: python validation/validate_6dof.py [--cases A.yaml ...] [--no-plots]
       [--no-gravity] [--fit-window 1.5] [--vehicle-dir DIR] [--mcap-dir DIR]
       [--json FILE]
"""

import argparse
import copy
import json
import math
from pathlib import Path
import sys
import time

import numpy as np

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
sys.path.insert(0, str(ROOT))

from yaw_predictor.analysis.sixdof import compare as cmp  # noqa: E402
from yaw_predictor.analysis.sixdof.cases import load_sixdof_case, run_case  # noqa: E402
from yaw_predictor.analysis.sixdof.rocketpy_io import (  # noqa: E402
    EnvironmentAtmosphere, flight_from_rocketpy, flight_states, vehicle_mapping_from_rocket,
    yaw_at_nodes)
from yaw_predictor.flight.vehicle import vehicle_from_mapping  # noqa: E402
from yaw_predictor.theory import wkb  # noqa: E402

IDENTIFY_NOISE = 1e-4      # rad (0.006 deg) per axis, added to the 6-DOF yaw
IDENTIFY_WINDOWS = ((0.0, 15.0), None)   # s after burnout; None: the whole record
VARIANTS = (('eq3', 'Eq. 3 (library)'), ('eq3_gravity', "Eq. 3 + gravity in V'/V"))


def beat_window(c, r, cycles=1.5, lo=0.3, hi=12.0):
    """Window length (s) of `cycles` periods of the predicted beat, for modal_analysis."""
    beat = np.abs(r.nutation_rate - r.precession_rate) * c.speed

    def length(tc):
        i = min(int(np.searchsorted(c.time, tc)), len(c.time) - 1)
        return float(np.clip(cycles * 2 * math.pi / max(beat[i], 1e-9), lo, hi))
    return length


def vacuum_ratio_measured(c, r, modal):
    """
    Measured E/E_vac of each mode: its amplitude over the WKB's vacuum amplitude.

    The WKB vacuum amplitude of a mode is its predicted amplitude divided by the
    predicted E/E_vac (wkb.vacuum_amplitude_ratio) at the same point.
    """
    ratio = wkb.vacuum_amplitude_ratio(r, c)
    out = []
    for amp_meas, amp_pred in ((modal.fast_amp, r.nutation_amp),
                               (modal.slow_amp, r.precession_amp)):
        rp = np.interp(modal.time, c.time, ratio)
        ap = np.interp(modal.time, c.time, amp_pred)
        out.append(amp_meas * rp / ap)
    return ratio, out


def analyse(case_path, fit_window, gravity_off=False):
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
    xi = cmp.measured_yaw(sim)
    t = base.time
    window = (t > 0.0) & (t <= fit_window)
    results = {}
    from yaw_predictor.analysis.replay.offline import flight_metrics, predict_flight
    for key, _ in VARIANTS:
        c = base if key == 'eq3' else cmp.with_gravity_deceleration(
            base, g=float(case.data.get('environment', {}).get('gravity', 9.80665)))
        fit = cmp.fit_wkb(c, xi, window)
        r = fit.result
        after = 2 * math.pi / abs(r.nutation_rate[fit.fit_index] * c.speed[fit.fit_index])
        length = beat_window(c, r)
        modal = cmp.modal_analysis(t, xi, length)
        modal_wkb = cmp.modal_analysis(t, r.xi, length)
        m = cmp.compare(c, fit, xi, after, modal, modal_wkb)
        exact = cmp.exact_linear(c, fit)
        score = t >= after
        m['exact_vs_6dof_rel'] = float(np.sqrt(np.mean(np.abs(exact - xi)[score] ** 2)
                                               / np.mean(np.abs(xi[score]) ** 2)))
        m['wkb_vs_exact_rel'] = float(np.sqrt(np.mean(np.abs(exact - r.xi)[score] ** 2)
                                              / np.mean(np.abs(exact[score]) ** 2)))
        m['scored_from_s'] = after
        # The product's own replay path (yaw-predictor replay), with the matching damping:
        # the gravity variant through the core option (inverse-square g).
        pred = predict_flight(sim.series, vehicle, atm, fit_window=fit_window,
                              gravity_damping=key != 'eq3')
        rm = flight_metrics(sim.series, pred)
        m['replay_coverage'] = rm['coverage']
        m['replay_ratio_median'] = rm['upper_bound_ratio_median']
        ratio, ratio_meas = vacuum_ratio_measured(c, r, modal)
        results[key] = {'c': c, 'fit': fit, 'modal': modal, 'modal_wkb': modal_wkb,
                        'metrics': m, 'ratio': ratio, 'ratio_meas': ratio_meas,
                        'exact': exact, 'replay': rm}
    replay_metrics = {key: res['replay'] for key, res in results.items()}
    gravity = float(case.data.get('environment', {}).get('gravity', 9.80665))
    ident = identify_case(sim, mapping, vehicle, atm, gravity)
    return {'case': case, 'mapping': mapping, 'vehicle': vehicle, 'sim': sim, 'xi': xi,
            'checks': checks, 'results': results, 'replay': replay_metrics,
            'identify': ident}


def wrong_prior(mapping):
    """Return the converted vehicle mapping with CM_alpha x 0.8, damping x 1.5, Magnus."""
    m = copy.deepcopy(mapping)
    for key, factor in (('CM_alpha', 0.8), ('CMq_plus_CMalphadot', 1.5)):
        m['aero'][key]['value'] = [factor * v for v in m['aero'][key]['value']]
    m['aero']['CMp_alpha'] = 3.0
    return m


def identify_case(sim, mapping, vehicle, atm, gravity):
    """Identify D, M, T from the noisy 6-DOF yaw, starting from a wrong prior."""
    from yaw_predictor.analysis.identify import identify
    from yaw_predictor.flight.simulation import SimulatedFlight, TopicSeries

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
            res = identify(noisy, prior, atmosphere=atm, gravity=g, window=window)
            ref = vehicle.parameters(res.reference_mach, 0.0, 1.0)
            truth = {'D': float(ref.D), 'M': float(ref.M), 'T': float(ref.T)}
            out.append({'gravity': g, 'window': window, 'result': res, 'truth': truth})
    return out


def plot_case(out, path):
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt

    case, xi = out['case'], out['xi']
    a, b = out['results']['eq3'], out['results']['eq3_gravity']
    c = a['c']
    t, h_km = c.time, c.altitude / 1e3
    fig, ax = plt.subplots(3, 1, figsize=(7.2, 8.6), dpi=80)
    ax[0].plot(t, np.degrees(np.abs(xi)), color='k', lw=0.6, label='RocketPy |xi| (total AoA)')
    for res, col, lab in ((a, 'tab:red', 'Eq. 3'), (b, 'tab:blue', "Eq. 3 + gravity V'/V")):
        r = res['fit'].result
        ax[0].plot(t, np.degrees(r.upper), color=col, lw=1.2, label=f'WKB bounds, {lab}')
        ax[0].plot(t, np.degrees(r.lower), color=col, lw=1.2)
    ax[0].axvspan(t[0], t[res['fit'].window].max(), color='0.85', label='fit window')
    ax[0].set_xlabel('time since burnout (s)')
    ax[0].set_ylabel('angle of attack (deg)')
    ax[0].set_title(f'{case.name}: 6-DOF total angle of attack and predicted bounds',
                    fontsize=10)
    ax[0].legend(fontsize=7, loc='upper left', ncol=2)
    top = ax[0].secondary_xaxis('top', functions=(
        lambda x: np.interp(x, t, h_km), lambda y: np.interp(y, h_km, t)))
    top.set_xticks(np.arange(10 * math.ceil(h_km[0] / 10), h_km[-1], 10))
    top.set_xlabel('altitude (km)', fontsize=8)

    m, r = a['modal'], a['fit'].result
    every = slice(None, None, max(1, len(m.time) // 45))
    hm = np.interp(m.time, t, h_km)[every]
    ax[1].plot(h_km, r.nutation_rate * c.speed, color='tab:red', label='Eq. 42 nutation')
    ax[1].plot(h_km, r.precession_rate * c.speed, color='tab:orange',
               label='Eq. 42 precession')
    ax[1].plot(h_km, c.roll_rate * out['vehicle'].axial_inertia
               / out['vehicle'].transverse_inertia, color='0.5', ls=':',
               label='vacuum nutation p Ix/I')
    ax[1].plot(hm, m.fast[every], 'o', ms=3, color='k', mfc='none',
               label='RocketPy nutation (matrix pencil)')
    ax[1].plot(hm, m.slow[every], 's', ms=3, color='k', mfc='none',
               label='RocketPy precession (matrix pencil)')
    ax[1].set_xlabel('altitude (km)')
    ax[1].set_ylabel('modal frequency (rad/s)')
    ax[1].legend(fontsize=7)
    ax[1].grid(alpha=0.3)

    for res, col, lab in ((a, 'tab:red', 'Eq. 3'), (b, 'tab:blue', 'Eq. 3 + gravity')):
        ax[2].plot(h_km, res['ratio'], color=col, label=f'WKB E/E_vac, {lab}')
        sub = slice(None, None, max(1, len(res['modal'].time) // 45))
        hm = np.interp(res['modal'].time, t, h_km)[sub]
        ax[2].plot(hm, res['ratio_meas'][0][sub], 'o', ms=3, color=col, mfc='none',
                   label=f'RocketPy nutation amp. / E_vac of {lab}')
        ax[2].plot(hm, res['ratio_meas'][1][sub], 's', ms=3, color=col, mfc='none',
                   label=f'RocketPy precession amp. / E_vac of {lab}')
    ax[2].set_xlabel('altitude (km)')
    ax[2].set_ylabel('E / E_vacuum')
    ax[2].legend(fontsize=7)
    ax[2].grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=80)
    plt.close(fig)


def identify_table(outs):
    lines = ['| case | gravity term | window (s) | Mach ref | D fit / RocketPy | '
             'M fit / RocketPy | T fit / RocketPy | prior / RocketPy (D, M, T) | '
             'residual / noise |', '|' + '---|' * 9]
    for o in outs:
        for row in o['identify']:
            r, tr = row['result'], row['truth']
            win = 'all' if row['window'] is None else f'{row["window"][0]:g}-{row["window"][1]:g}'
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
        ('replay (offline): coverage', lambda o, m: f'{m["replay_coverage"]:.1%}'),
        ('replay (offline): upper / peak, median',
         lambda o, m: f'{m["replay_ratio_median"]:.3f}'),
    ]
    cols = [(o, key) for o in outs for key, _ in VARIANTS]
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
    args = ap.parse_args(argv)
    outs = []
    for path in args.cases:
        out = analyse(path, args.fit_window, gravity_off=args.no_gravity)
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
            png = args.img_dir / f'sixdof_{out["case"].name}.png'
            plot_case(out, png)
            from yaw_predictor.analysis.identify import plot
            ident = args.img_dir / f'sixdof_identify_{out["case"].name}.png'
            plot(out['identify'][2]['result'], ident)
            for p in (png, ident):
                print(f'  wrote {p.relative_to(ROOT) if p.is_relative_to(ROOT) else p} '
                      f'({p.stat().st_size / 1024:.0f} kB)')
    print()
    print(table(outs))
    print()
    print(identify_table(outs))
    if args.json:
        data = {o['case'].name: {
            'checks': o['checks'], 'replay': o['replay'],
            'identify': [{'gravity': row['gravity'], 'window': row['window'],
                          'truth': row['truth'], **row['result'].summary()}
                         for row in o['identify']],
            **{k: o['results'][k]['metrics'] for k, _ in VARIANTS}} for o in outs}
        args.json.write_text(json.dumps(data, indent=1))
    return 0


if __name__ == '__main__':
    sys.exit(main())
