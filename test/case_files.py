# Copyright 2026 The yaw_predictor authors
# SPDX-License-Identifier: Apache-2.0
"""The embedded vehicle and case as mappings, and copies of them with one entry changed."""

import copy

import yaml

from yaw_predictor.flight.case import default_case_path
from yaw_predictor.flight.vehicle import default_vehicle_path


def vehicle_data():
    with open(default_vehicle_path(), encoding='utf-8') as f:
        return yaml.safe_load(f)


def case_data():
    """Return the default case with its vehicle inline, to 60 km in 50 points."""
    with open(default_case_path(), encoding='utf-8') as f:
        data = yaml.safe_load(f)
    data['vehicle'] = vehicle_data()
    data['output'] = {'until_altitude': 60000.0, 'points': 50}
    return data


def mutated(data, path, value=KeyError):
    """Copy of data with the entry at `path` (a tuple of keys) replaced or deleted."""
    out = copy.deepcopy(data)
    node = out
    for key in path[:-1]:
        node = node[key]
    if value is KeyError:
        del node[path[-1]]
    else:
        node[path[-1]] = value
    return out
