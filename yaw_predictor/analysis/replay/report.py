# Copyright 2026 The yaw_predictor authors
# SPDX-License-Identifier: Apache-2.0
"""The replay report: DIR/metrics.json, DIR/report.md and its PNG plots."""

import json
from pathlib import Path

from yaw_predictor.plotting.replay import (
    plot_bounds, plot_delta, plot_density, plot_frequencies)


def _fmt(v, fmt='{:.3f}'):
    return 'n/a' if v is None else fmt.format(v)


def write_report(out_dir, series, pred, metrics, source='', notes=()):
    """Write metrics.json, report.md and the plots into out_dir; return report.md's path."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    with open(out / 'metrics.json', 'w', encoding='utf-8') as f:
        json.dump(metrics, f, indent=2, default=float)
    plot_bounds(series, pred, out / 'bounds.png')
    plot_frequencies(pred, out / 'frequencies.png')
    plot_density(pred, out / 'density.png')
    plot_delta(pred, out / 'wkb_delta.png')
    crit = metrics.get('critical_altitude_m')
    damping = ('rho D + gravity share (--gravity-damping)' if metrics.get('gravity_damping')
               else 'rho D (as printed)')
    lines = [
        f'# Replay report: {source}', '',
        *(f'> {n}' for n in notes), '' if notes else '',
        '| metric | value |', '|---|---|',
        f'| samples compared | {metrics.get("samples")} |',
        f'| coverage (measured inside bounds) | {_fmt(metrics.get("coverage"))} |',
        f'| coverage where wkb_delta_max <= {metrics.get("trusted_delta_max", 0.1)} | '
        f'{_fmt(metrics.get("coverage_trusted"))} |',
        f'| upper bound / measured local peak, median | '
        f'{_fmt(metrics.get("upper_bound_ratio_median"))} |',
        f'| coverage of the bounds at confidence {metrics.get("bound_confidence")} | '
        f'{_fmt(metrics.get("coverage_confidence"))} |',
        f'| their upper bound / measured local peak, median | '
        f'{_fmt(metrics.get("upper_bound_ratio_median_confidence"))} |',
        f'| critical altitude (predicted) | '
        f'{"none" if crit is None else f"{crit / 1000:.2f} km"} |',
        f'| fit window | {metrics.get("fit_window_s")} s '
        f'({metrics.get("fit", {}).get("method", "")}) |',
        f'| rejected input samples | {metrics.get("rejected_samples")} |',
        f'| damping term of Eq. 3 | {damping} |',
        "| forced response to the path's curvature | "
        + ('carried (--no-path-curvature: the free motion) |' if metrics.get('path_curvature')
           else 'not carried: the free motion |'),
        "| beyond the linear theory from (Eq. 28's running max > 0.1) | "
        + ('nowhere |' if metrics.get('beyond_theory_from_altitude_m') is None else
           f'{metrics["beyond_theory_from_altitude_m"] / 1000:.1f} km, '
           f'{metrics["beyond_theory_from_time_s"]:.1f} s: the bounds are indicative above |'),
        '',
        '## Input samples', '',
        'Expected: the span of the stamps over the period they show; a gap is the '
        'longest interval between two samples.', '',
        '| topic | received | expected | largest gap |', '|---|---|---|---|',
        *(f'| {k} | {st["received"]} | {st["expected"]} | '
          f'{_fmt(st["largest_gap_s"])} s |'
          for k, st in metrics.get('topics', {}).items()),
        *(['', f'> Fit: {metrics["fit"]["note"]}']
          if metrics.get('fit', {}).get('note') else []),
        '',
        '## Measured total yaw and the predicted bounds', '', '![bounds](bounds.png)', '',
        '## Modal frequencies', '', '![frequencies](frequencies.png)', '',
        '## Density and critical density', '', '![density](density.png)', '',
        '## WKB error', '',
        'Where the running maximum exceeds about 0.1 the approximation is not trusted.', '',
        '![wkb delta](wkb_delta.png)', '',
    ]
    if metrics.get('note'):
        lines.insert(2, f'> {metrics["note"]}')
    (out / 'report.md').write_text('\n'.join(lines), encoding='utf-8')
    return out / 'report.md'
