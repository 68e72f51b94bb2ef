# Copyright 2026 The yaw_predictor authors
# SPDX-License-Identifier: Apache-2.0
"""
The sample streams: block b of BLOCK samples from `SeedSequence(seed, spawn_key=(b,))`.

So sample i is the same whatever the chunking, the number of workers or N itself. A
draw is a correlated standard normal (the Spec's Cholesky factor), a uniform one
through the normal CDF (a Gaussian copula), mapped by Parameter.values.
"""

import numpy as np

BLOCK = 1024              # samples per random block: the unit of the sample streams


def draw_block(spec, seed, block):
    """Return the draws (BLOCK, parameters) of sample block `block` (in key order)."""
    from scipy.special import ndtr
    rng = np.random.Generator(np.random.PCG64(np.random.SeedSequence(seed, spawn_key=(block,))))
    z = rng.standard_normal((BLOCK, len(spec.parameters)))
    if spec.chol is not None:
        z = z @ spec.chol.T
    u = ndtr(z)
    return np.stack([p.values(z[:, j], u[:, j]) for j, p in enumerate(spec.parameters)],
                    axis=1)


def draws(spec, seed, start, stop):
    """Return the draws of samples start..stop-1 (rows), block by block."""
    out = np.empty((stop - start, len(spec.parameters)))
    for b in range(start // BLOCK, (stop - 1) // BLOCK + 1):
        lo, hi = max(start, b * BLOCK), min(stop, (b + 1) * BLOCK)
        out[lo - start:hi - start] = draw_block(spec, seed, b)[lo - b * BLOCK:hi - b * BLOCK]
    return out
