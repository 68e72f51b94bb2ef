# Copyright 2026 The yaw_predictor authors
# SPDX-License-Identifier: Apache-2.0
"""
The dispersion's figures: quantiles, P(peak > limit) with its interval, sensitivity.

summarise builds summary.json's mapping from a run's draws and per-sample columns,
reproducibly (no timings in it).
"""

import math

import numpy as np

from yaw_predictor.analysis.dispersion.draws import BLOCK
from yaw_predictor.theory import kernels as K

QUANTILES = (('p01', 0.01), ('p05', 0.05), ('p50', 0.50), ('p95', 0.95), ('p99', 0.99))
CONFIDENCE = 0.95         # of the interval on P(peak > limit)


def quantiles(x):
    """Return {'p01': ..., 'p99': ...} of the finite values of x (None if there are none)."""
    x = np.asarray(x, float)
    x = x[np.isfinite(x)]
    if not len(x):
        return {k: None for k, _ in QUANTILES}
    q = np.quantile(x, [f for _, f in QUANTILES])
    return {k: float(v) for (k, _), v in zip(QUANTILES, q)}


def wilson_interval(k, n, confidence=CONFIDENCE):
    """Return the Wilson score interval (low, high) of a binomial proportion k / n."""
    from scipy.special import ndtri
    z = float(ndtri(0.5 + 0.5 * confidence))
    p = k / n
    den = 1.0 + z * z / n
    mid = (p + z * z / (2 * n)) / den
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / den
    # At k = 0 (k = n) the bound is 0 (1) exactly; rounding would leave ~1e-18.
    return (0.0 if k == 0 else max(0.0, mid - half)), (1.0 if k == n else min(1.0, mid + half))


def _ranks(x):
    from scipy.stats import rankdata
    return rankdata(x)


SENSITIVITY_BINS = 10      # equal-count bins of a parameter for its variance share


def sensitivity(spec, d, peak):
    """
    Rank the parameters by what drives the peak: variance shares and rank correlations.

    Returns (shares, fractions, correlations, swings), largest share first. fraction: the
    first-order variance share of the peak (the correlation ratio eta^2: the variance of
    the peak's mean over SENSITIVITY_BINS equal-count bins of the parameter, over the
    peak's variance; it sees effects that are not monotonic, e.g. of |beta|); share:
    the fractions normalised to sum 1. correlation: Spearman's rho (signed). swing: the
    median peak of the samples in a parameter's lowest and highest decile (rad), for the
    tornado chart.
    """
    ok = np.isfinite(peak)
    y = peak[ok]
    rp = _ranks(y)
    var = float(np.var(y)) if len(y) else 0.0
    rho, swing, frac = {}, {}, {}
    for j, p in enumerate(spec.parameters):
        x = d[ok, j]
        rx = _ranks(x)
        c = np.corrcoef(rx, rp)[0, 1] if len(rp) > 2 and np.ptp(rp) > 0 else 0.0
        rho[p.key] = float(c) if np.isfinite(c) else 0.0
        # Equal-count bins by rank (ties share a bin), the conditional means' variance.
        b = np.minimum((rx - 1) * SENSITIVITY_BINS // max(len(x), 1),
                       SENSITIVITY_BINS - 1).astype(np.intp)
        counts = np.bincount(b, minlength=SENSITIVITY_BINS)
        sums = np.bincount(b, weights=y, minlength=SENSITIVITY_BINS)
        used = counts > 0
        means = sums[used] / counts[used]
        between = float(np.sum(counts[used] * (means - y.mean()) ** 2) / len(y)) if len(y) \
            else 0.0
        frac[p.key] = between / var if var > 0 else 0.0
        lo, hi = np.quantile(x, [0.1, 0.9]) if len(x) else (np.nan, np.nan)
        sel_lo, sel_hi = x <= lo, x >= hi
        swing[p.key] = (float(np.median(y[sel_lo])) if sel_lo.any() else None,
                        float(np.median(y[sel_hi])) if sel_hi.any() else None)
    total = sum(frac.values())
    shares = {k: (f / total if total > 0 else 0.0) for k, f in frac.items()}
    order = sorted(shares, key=lambda k: (-shares[k], k))
    return ({k: shares[k] for k in order}, {k: frac[k] for k in order},
            {k: rho[k] for k in order}, {k: swing[k] for k in order})


def summarise(job, d, cols, limit_deg=None):
    """Return the summary.json mapping (the documented keys first; no timings: reproducible)."""
    peak = cols['peak_yaw_rad']
    n = job.samples
    has_crit = np.isfinite(cols['critical_altitude_m'])
    shares, frac, rho, swing = sensitivity(job.spec, d, peak)
    s = {
        'samples': n,
        'seed': job.seed,
        'peak_yaw_rad': quantiles(peak),
        'peak_yaw_all_rad': quantiles(cols['peak_yaw_all_rad']),
        'beyond_theory_fraction': float(np.mean(cols['peak_beyond_theory'])),
        'critical_altitude_m': quantiles(cols['critical_altitude_m']),
        'untrusted_fraction': float(np.mean(~cols['trusted'])),
        'no_trusted_fraction': float(np.mean(~np.isfinite(peak))),
        'untrusted_anywhere_fraction': float(np.mean(~(cols['wkb_delta_max'] <= K.TRUST_LIMIT))),
        'sensitivity': shares,
    }
    if limit_deg is not None:
        limit = math.radians(limit_deg)
        # A sample with no trusted part (flagged from burnout: e.g. not oscillatory there)
        # counts as exceeding: its motion is not bounded by the theory anywhere.
        k = int(np.count_nonzero(~(peak <= limit)))
        s['limit_deg'] = float(limit_deg)
        s['p_exceed'] = k / n
        s['p_exceed_ci'] = list(wilson_interval(k, n))
        s['p_exceed_ci_method'] = f'Wilson score, {100 * CONFIDENCE:g} %'
        # The whole coast's peak, beyond the theory included: the conservative figure.
        k_all = int(np.count_nonzero(cols['peak_yaw_all_rad'] > limit))
        s['p_exceed_all'] = k_all / n
        s['p_exceed_all_ci'] = list(wilson_interval(k_all, n))
    s.update({
        'peak_yaw_deg': {q: (None if v is None else math.degrees(v))
                         for q, v in s['peak_yaw_rad'].items()},
        'peak_altitude_m': quantiles(cols['peak_altitude_m']),
        'critical_fraction': float(np.mean(has_crit)),
        'critical_time_s': quantiles(cols['critical_time_s']),
        'yaw_at_altitude_rad': {f'{a:g}': quantiles(cols['upper_at'][:, i])
                                for i, a in enumerate(job.spec.altitudes)},
        'trust_limit': K.TRUST_LIMIT,
        'regime_end': {name: int(np.count_nonzero(cols['regime_end'] == i))
                       for i, name in enumerate(K.REGIME_NAMES)},
        'sensitivity_variance_fraction': frac,
        'sensitivity_rank_correlation': rho,
        'sensitivity_peak_deciles_rad': {k: list(v) for k, v in swing.items()},
        'parameters': {p.key: _describe(p) for p in job.spec.parameters},
        'points': job.points,
        'path': 'coast per sample' if job.coasts else (
            'straight per sample' if job.model == 'straight' else 'shared coast'),
        'gravity_damping': job.gravity,
        # The bounds are the full motion's: the forced response to the path's curvature
        # is in them where the model carries it (on a coast), as in predict().
        'path_curvature_forcing': job.forced,
        'path_curvature': job.forced,
        'model': job.physics,
        'peak_yaw_free_rad': quantiles(cols['peak_free_rad']),
        'peak_forced_rad': quantiles(cols['peak_forced_rad']),
        'beyond_theory_altitude_m': quantiles(cols['beyond_theory_altitude_m']),
        'block': BLOCK,
    })
    return s


def _describe(p):
    if p.kind == 'normal':
        d = {'normal': {'rel': p.a} if p.rel else p.a}
    else:
        d = {'uniform': {'rel': [p.a, p.b]} if p.rel else [p.a, p.b]}
    d['nominal'] = None if p.table else p.nominal
    d['column'] = p.column
    return d
