# Copyright 2026 The yaw_predictor authors
# SPDX-License-Identifier: Apache-2.0
"""The compiled batch engine's helper thread: shared by callers, errors handed back."""

from dataclasses import replace
import threading

import numpy as np
import pytest

from yaw_predictor.flight.case import default_case_path, load_case, sample_distances
from yaw_predictor.theory import kernels as K
from yaw_predictor.theory import wkb_compiled

pytestmark = pytest.mark.skipif(not wkb_compiled.AVAILABLE, reason='numba not installed')


@pytest.fixture(scope='module')
def path():
    """Return (case, path states) of the embedded coast at 6000 points (two shares)."""
    case = replace(load_case(default_case_path()), points=6000)
    return case, case.path.state(sample_distances(case))


def _run(case, st):
    cols, _, _ = wkb_compiled.evaluate_path(st, case.atmosphere, case.vehicle,
                                            K.KD_CORRECTED, True, case.xi0, 0j, forced=True)
    return cols


def test_concurrent_callers_get_the_one_thread_columns(path):
    """Four threads at once on two-thread calls: each gets the one-thread columns, bit for bit."""
    case, st = path
    wkb_compiled.THREADS = 1
    try:
        ref = _run(case, st)
        wkb_compiled.THREADS = 2
        results, errors = [None] * 4, []

        def call(k):
            try:
                for _ in range(5):
                    results[k] = _run(case, st)
            except Exception as e:   # reported below, not lost in the thread
                errors.append(e)

        threads = [threading.Thread(target=call, args=(k,)) for k in range(4)]
        for t in threads:
            t.start()
        for t in threads:
            t.join(60.0)
        assert not errors
        for cols in results:
            for key in ('upper', 'lower', 'beta', 'alpha', 'delta', 'forced', 'regime'):
                assert np.array_equal(cols[key], ref[key], equal_nan=True), key
    finally:
        wkb_compiled.THREADS = None


def test_an_error_on_the_helper_reaches_the_caller_and_frees_it(path):
    """A stage that raises on the helper thread raises in the caller; the next call runs."""
    case, st = path
    helper = wkb_compiled._helper()
    assert helper.claim()

    def fail(lo, hi):
        if lo > 0:   # the helper's share only; the caller's runs
            raise RuntimeError(f'share {lo}..{hi}')

    try:
        with pytest.raises(RuntimeError, match='share 3..6'):
            wkb_compiled._split(fail, helper, 6)
    finally:
        helper.release()
    wkb_compiled.THREADS = 2
    try:
        assert np.all(np.isfinite(_run(case, st)['upper']))
    finally:
        wkb_compiled.THREADS = None
