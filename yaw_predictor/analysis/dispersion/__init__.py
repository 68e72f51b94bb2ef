# Copyright 2026 The yaw_predictor authors
# SPDX-License-Identifier: Apache-2.0
"""
Dispersion analysis: a Monte Carlo over a case's uncertainties (`yaw-predictor dispersion`).

The case's `dispersion:` section names the case values it perturbs by their dotted
paths (docs/dispersion.md): each entry is `{normal: SIGMA}` about the case's
value (SIGMA in the value's units, or `{rel: R}` of it) or `{uniform: [LOW, HIGH]}`
(or `{uniform: {rel: [LO, HI]}}`, factors of the value). An aero coefficient given as a
Mach table is perturbed as a whole: `{rel: ...}` scales it, an absolute SIGMA shifts
it. Two reserved keys: `altitudes_m` (where the yaw is reported) and `correlations`
(a list of `[KEY, KEY, R]`, a Gaussian copula: every draw is a correlated standard
normal, a uniform one through the normal CDF).

Engine. A dispersion is a set of perturbed cases, so it runs on the stability maps'
compiled engine (prediction/maps/compiled.py, the kernels of theory/kernels.py) with
per-sample values: `GridEvaluator.for_cases` for mass properties, aero scales and
offsets, start states, roll rates and initial yaw, `integrate_coasts(drags=...)` for
per-sample coasts (A / 2m and CD change the path). Coasts are only integrated when a
dispersed value changes the path; otherwise the case's own path is shared.

Chunks and streams. The samples are drawn in fixed blocks of BLOCK samples, block b
from `SeedSequence(seed, spawn_key=(b,))`, so sample i is the same whatever the
chunking, the number of workers or N itself. A chunk (a task) is CHUNK_BLOCKS blocks;
per-sample results are a few floats, so memory stays bounded by a chunk's coasts and
the N-long result columns. Without a scheduler the chunks run in this process; with
`scheduler=ADDRESS` they go to a Dask distributed cluster. The results are placed by
sample number, so the summary is the same either way.

The modules, in the order a run goes through them: spec.py (the `dispersion:` section
into a Spec), draws.py (the sample streams), samples.py (draws into per-sample case
values, and their checks), job.py (the Job a chunk needs), runner.py (the chunks, here
or on Dask, and the per-sample columns), statistics.py (summary.json's figures). The
files are io/dispersion_files.py's, the report lines the command line's (apps/cli.py).
This module gathers the names callers use.
"""

from yaw_predictor.analysis.dispersion.draws import BLOCK, draw_block, draws
from yaw_predictor.analysis.dispersion.job import CHUNK_BLOCKS, Job, make_job, MAX_SAMPLES
from yaw_predictor.analysis.dispersion.runner import (
    connect, OUTPUT_COLUMNS, OUTPUTS, Result, run, run_chunk, run_dask, run_dispersion,
    run_job, run_local, sample_columns)
from yaw_predictor.analysis.dispersion.samples import check_values, sample_case, sample_values
from yaw_predictor.analysis.dispersion.spec import (
    nominal_values, Parameter, parse_spec, RESERVED, Spec)
from yaw_predictor.analysis.dispersion.statistics import (
    quantiles, sensitivity, summarise, wilson_interval)
from yaw_predictor.theory.kernels import TRUST_LIMIT

__all__ = (
    'BLOCK', 'CHUNK_BLOCKS', 'MAX_SAMPLES', 'OUTPUTS', 'OUTPUT_COLUMNS', 'RESERVED',
    'TRUST_LIMIT', 'Job', 'Parameter', 'Result', 'Spec', 'check_values', 'connect',
    'draw_block', 'draws', 'make_job', 'nominal_values', 'parse_spec', 'quantiles', 'run',
    'run_chunk', 'run_dask', 'run_dispersion', 'run_job', 'run_local', 'sample_case',
    'sample_columns', 'sample_values', 'sensitivity', 'summarise', 'wilson_interval')
