# Copyright 2026 The yaw_predictor authors
# SPDX-License-Identifier: Apache-2.0
"""
Figures for people, one module per product (matplotlib, imported lazily, Agg backend).

prediction (predict --plot), replay (the replay report), maps, identify.
"""


def pyplot():
    """Return matplotlib.pyplot on the Agg backend (files only, never a display)."""
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    return plt
