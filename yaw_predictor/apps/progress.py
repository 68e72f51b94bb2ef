# Copyright 2026 The yaw_predictor authors
# SPDX-License-Identifier: Apache-2.0
"""Progress lines on stderr for long commands (map, dispersion)."""

import math
import sys
import time


def stderr_progress(prefix='yaw-predictor map', stream=None, every=0.1):
    """
    Return a progress(done, total) callback printing each `every` of the grid.

    Its `note(text)` prints one line with the same prefix (the first-run compile).
    """
    stream = stream or sys.stderr
    state = {'next': every, 't0': time.perf_counter()}

    def progress(done, total):
        frac = done / total
        if frac + 1e-12 >= state['next'] or done == total:
            el = time.perf_counter() - state['t0']
            print(f'{prefix}: {done}/{total} cases ({100 * frac:.0f} %), {el:.1f} s',
                  file=stream, flush=True)
            state['next'] = (math.floor(frac / every + 1e-9) + 1) * every

    def note(text):
        print(f'{prefix}: {text}', file=stream, flush=True)
    progress.note = note
    return progress
