# Copyright 2026 The yaw_predictor authors
# SPDX-License-Identifier: Apache-2.0
"""The physics model: one set of options, one set of defaults, recorded by every output."""

import numpy as np
import pytest
import yaml

from yaw_predictor.errors import InputError
from yaw_predictor.flight.case import case_from_mapping, default_case_path
from yaw_predictor.flight.model import Model, model_from_case_mapping, model_from_config
from yaw_predictor.flight.vehicle import load_yaml
from yaw_predictor.prediction.batch import predict


def test_the_defaults_are_the_full_model_everywhere():
    full = Model()
    assert full.gravity_damping and full.path_curvature and full.forced
    assert model_from_case_mapping(None) == full
    params = yaml.safe_load((default_case_path().parents[2] / 'config' / 'params.yaml')
                            .read_text())['yaw_predictor_node']['ros__parameters']
    node = model_from_config(params)
    assert (node.gravity_damping, node.path_curvature, node.model_error,
            node.bound_confidence) == (full.gravity_damping, full.path_curvature,
                                       full.model_error, full.bound_confidence)


def test_the_forcing_needs_gravitys_damping_and_the_record_says_so():
    m = Model(gravity_damping=False)
    assert not m.forced
    rec = m.record()
    assert rec['gravity_damping'] is False and rec['path_curvature'] is False


@pytest.mark.parametrize('theory, key', [({'path_curvature': 'yes'}, 'theory.path_curvature'),
                                         ({'gravity_damping': 1}, 'theory.gravity_damping'),
                                         ({'model_error': -1.0}, 'theory.model_error')])
def test_bad_options_are_refused_by_name(theory, key):
    with pytest.raises(InputError, match=key):
        model_from_case_mapping(theory)


def test_an_engine_refuses_an_option_it_cannot_honour_in_one_line():
    with pytest.raises(InputError, match='maps: path_curvature=true is not honoured'):
        Model().refuse('maps', path_curvature=False)
    Model(path_curvature=False).refuse('maps', path_curvature=False)


def test_predict_honours_and_records_the_cases_model():
    data = load_yaml(default_case_path())
    data['output'] = {'until_altitude': 60000.0, 'points': 400}
    on_cols, on = predict(case_from_mapping(data, default_case_path().parent))
    data['theory'] = {'path_curvature': False}
    off_cols, off = predict(case_from_mapping(data, default_case_path().parent))
    assert on['model']['path_curvature'] and not off['model']['path_curvature']
    assert on['path_curvature'] and not off['path_curvature']
    assert np.max(on_cols['yaw_forced_rad']) > 0.0 == np.max(off_cols['yaw_forced_rad'])
    assert np.array_equal(off_cols['yaw_upper_rad'], on_cols['yaw_upper_free_rad'])
