# Copyright 2026 The yaw_predictor authors
# SPDX-License-Identifier: Apache-2.0
"""
yaw_predictor: Stone's closed-form theory of the yaw motion of a coasting, spinning rocket.

The public API (SI units, radians):

    from yaw_predictor import load_case, predict
    case = load_case('my_case.yaml')          # or default_case() for the embedded one
    cols = predict(case)                      # method='wkb' (default) or 'exact'
    cols['yaw_upper_rad'], cols.summary['critical_altitude_m']

`predict` returns the columns of `yaw-predictor predict`'s CSV (batch.COLUMNS) as numpy
arrays in a dict, with the run's summary as its `summary` attribute. The names are
imported on first use, so `import yaw_predictor` stays cheap for the node.
"""

__all__ = ('default_case', 'load_case', 'predict', 'Prediction')

# The layers of the package, lowest first: a module imports its own layer or lower ones,
# never a higher one, and no two modules import each other, even inside a function
# (test/unit/test_import_layers.py reads this tuple and the sources). Every module and
# subpackage directly under yaw_predictor/ is one layer; this file, the public API,
# stands above them all.
LAYERS = (
    'errors',        # the exceptions every layer raises
    'theory',        # Stone's formulas: kernels, WKB, coefficients, curvature, quadrature
    'environment',   # atmospheres
    'io',            # sample series, message types, recordings (MCAP, rosbag2)
    'flight',        # vehicle, case, trajectory, the model's settings, the simulator
    'prediction',    # batch, streaming, fusion, forecast, confidence, maps
    'plotting',      # figures of the products (matplotlib)
    'analysis',      # replay, identify, dispersion, 6-DOF comparison
    'ros',           # the nodes and their rclpy-free parts
    'apps',          # the command line and the demo
)


def __getattr__(name):
    if name == 'load_case':
        from yaw_predictor.flight.case import load_case
        return load_case
    if name == 'default_case':
        from yaw_predictor.flight.case import default_case_path, load_case

        def default_case():
            """Return the embedded default case (a representative 9-inch sounding rocket)."""
            return load_case(default_case_path())
        return default_case
    if name in ('predict', 'Prediction'):
        from yaw_predictor.prediction import batch
        return getattr(batch, 'predict_columns' if name == 'predict' else name)
    raise AttributeError(f'module {__name__!r} has no attribute {name!r}')
