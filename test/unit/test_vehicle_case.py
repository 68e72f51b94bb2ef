# Copyright 2026 The yaw_predictor authors
# SPDX-License-Identifier: Apache-2.0
"""
Vehicle and case files: bad input is refused with the key named.

Each broken vehicle/case mapping must raise InputError whose message names the
offending key (the CLI's exit 2 on such files: integration/test_cli_predict.py).
"""

import copy
from pathlib import Path

from case_files import case_data, mutated, vehicle_data
import pytest

from yaw_predictor.errors import InputError
from yaw_predictor.flight.case import case_from_mapping, load_case
from yaw_predictor.flight.vehicle import default_vehicle_path, load_vehicle, vehicle_from_mapping

VEHICLE_ERRORS = [
    (('colour',), 'red', 'colour'),                       # unknown key
    (('aero', 'CL_alpha'), 3.0, 'CL_alpha'),
    (('mass',), KeyError, 'mass'),                        # missing key
    (('aero', 'CM_alpha'), KeyError, 'CM_alpha'),
    (('aero',), KeyError, 'aero'),
    (('mass',), -200.0, 'mass'),                          # wrong sign / magnitude
    (('transverse_inertia',), 0.0, 'transverse_inertia'),
    (('axial_inertia',), float('nan'), 'axial_inertia'),
    (('reference_area',), float('inf'), 'reference_area'),
    (('reference_length',), '9 in', 'reference_length'),
    (('mass',), True, 'mass'),
    (('aero', 'CD'), -0.1, 'CD'),
    (('aero', 'CD'), {'mach': [1.0, 0.8], 'value': [0.5, 0.6]}, 'CD.mach'),   # Mach tables
    (('aero', 'CD'), {'mach': [0.8, 1.2], 'value': [0.5]}, 'CD'),
    (('aero', 'CD'), {'mach': [0.8], 'value': [0.5], 'unit': 'x'}, 'CD'),
    (('aero', 'CN_alpha'), {'mach': [], 'value': []}, 'CN_alpha.mach'),
    (('aero', 'CN_alpha'), {'mach': [-1.0, 2.0], 'value': [9.0, 10.0]}, 'CN_alpha.mach'),
    (('aero', 'CN_alpha'), {'value': [9.0]}, 'CN_alpha.mach'),
    (('aero', 'CN_alpha'), {'mach': [0.8, 2.0], 'value': [9.0, float('nan')]},
     'CN_alpha.value'),
]


@pytest.mark.parametrize('path, value, key', VEHICLE_ERRORS,
                         ids=[f'{"/".join(p)}={v!r}' for p, v, _ in VEHICLE_ERRORS])
def test_bad_vehicle_names_the_key(path, value, key):
    with pytest.raises(InputError, match=key):
        vehicle_from_mapping(mutated(vehicle_data(), path, value))


def test_good_vehicle_loads_and_tables_interpolate():
    v = vehicle_from_mapping(vehicle_data())
    assert v.aero['CD'](1.1) == pytest.approx(0.62)
    assert v.aero['CD'](0.1) == pytest.approx(0.40)        # held below the table
    assert v.aero['CD'](9.0) == pytest.approx(0.32)        # and above it
    assert v.aero['CD'](1.3) == pytest.approx(0.5 * (0.62 + 0.55))
    assert v.parameters(3.0, 0.0, 1000.0).M < 0            # statically stable


CASE_ERRORS = [
    (('weather',), 'fine', 'weather'),
    (('vehicle',), KeyError, 'vehicle'),
    (('trajectory', 'model'), 'orbit', 'trajectory.model'),
    (('trajectory',), KeyError, 'trajectory'),
    (('trajectory', 'speed0'), -1.0, 'speed0'),
    (('trajectory', 'spin'), 'sometimes', 'spin'),
    (('trajectory', 'gamma0_deg'), float('nan'), 'gamma0_deg'),
    (('trajectory', 'drag'), 1.0, 'drag'),
    (('initial_yaw', 'alpha_deg'), 0.0, 'initial_yaw'),
    (('initial_yaw', 'gamma_deg'), 1.0, 'gamma_deg'),
    (('initial_yaw', 'beta_deg'), 'x', 'beta_deg'),
    (('output', 'points'), 2, 'points'),
    (('output', 'points'), 10.5, 'points'),
    (('output', 'until'), 1.0, 'until'),
    (('atmosphere', 'model'), 'mars', 'model'),
    (('vehicle', 'mass'), 0.0, 'mass'),
]


@pytest.mark.parametrize('path, value, key', CASE_ERRORS,
                         ids=[f'{"/".join(p)}={v!r}' for p, v, _ in CASE_ERRORS])
def test_bad_case_names_the_key(path, value, key, tmp_path):
    with pytest.raises(InputError, match=key):
        case_from_mapping(mutated(case_data(), path, value), tmp_path)


def test_bad_straight_path_and_files(tmp_path):
    data = case_data()
    data['trajectory'] = {'model': 'straight', 'altitude0': 5000.0, 'speed': 1000.0,
                          'gamma_deg': 80.0, 'roll_rate': 10.0}
    assert case_from_mapping(data, tmp_path).path.s_end > 0
    for key, value in (('gamma_deg', -5.0), ('speed', 0.0)):
        bad = copy.deepcopy(data)
        bad['trajectory'][key] = value
        with pytest.raises(InputError, match=key):
            case_from_mapping(bad, tmp_path)
    bad = copy.deepcopy(data)
    bad['output']['until_altitude'] = 1000.0
    with pytest.raises(InputError, match='until_altitude'):
        case_from_mapping(bad, tmp_path)
    # Files: broken YAML, YAML's .nan, a missing file, a relative vehicle path.
    (tmp_path / 'broken.yaml').write_text('mass: [1, 2\naero: {', encoding='utf-8')
    with pytest.raises(InputError, match='not valid YAML'):
        load_vehicle(tmp_path / 'broken.yaml')
    (tmp_path / 'nan.yaml').write_text(
        (Path(default_vehicle_path()).read_text(encoding='utf-8')
         .replace('mass: 200.0', 'mass: .nan')), encoding='utf-8')
    with pytest.raises(InputError, match='mass'):
        load_vehicle(tmp_path / 'nan.yaml')
    with pytest.raises(InputError, match='cannot read'):
        load_vehicle(tmp_path / 'absent.yaml')
    (tmp_path / 'case.yaml').write_text('vehicle: absent.yaml\n', encoding='utf-8')
    with pytest.raises(InputError, match='absent.yaml'):
        load_case(tmp_path / 'case.yaml')
    (tmp_path / 'list.yaml').write_text('- 1\n- 2\n', encoding='utf-8')
    with pytest.raises(InputError, match='mapping'):
        load_case(tmp_path / 'list.yaml')
