# Copyright 2026 The yaw_predictor authors
# SPDX-License-Identifier: Apache-2.0
"""
Vehicle and case files: bad input is refused with the key named; the CLI contract.

In-process, each broken vehicle/case mapping must raise InputError whose message
names the offending key. Then `yaw-predictor predict` as a real subprocess: a bad
file exits 2 with exactly one line on stderr and no traceback, and writes no CSV; the
default case exits 0 and writes the spec's columns, `points` rows, no NaN in the
numeric columns; `--method exact` (the numerical solution of Eq. 3) agrees with the
WKB beta/alpha where delta_max < 1e-2 to 2 % of the exact yaw bound (measured 0.95 %;
8.5e-3 where delta_max < 1e-3, 2.5e-4 below 1e-4).
"""

import copy
import csv
import math
from pathlib import Path
import shutil
import subprocess
import sys

import numpy as np
import pytest
import yaml

from yaw_predictor.errors import InputError
from yaw_predictor.flight.case import case_from_mapping, default_case_path, load_case
from yaw_predictor.flight.vehicle import default_vehicle_path, load_vehicle, vehicle_from_mapping

SPEC_COLUMNS = ('s_m', 'time_s', 'altitude_m', 'density_kg_m3', 'speed_m_s',
                'roll_rate_rad_s', 'nutation_rate_rad_s', 'precession_rate_rad_s',
                'nutation_amp_rad', 'precession_amp_rad', 'yaw_lower_rad', 'yaw_upper_rad',
                'beta_rad', 'alpha_rad', 'wkb_delta', 'wkb_delta_max', 'regime')


def _vehicle_data():
    with open(default_vehicle_path(), encoding='utf-8') as f:
        return yaml.safe_load(f)


def _case_data():
    with open(default_case_path(), encoding='utf-8') as f:
        data = yaml.safe_load(f)
    data['vehicle'] = _vehicle_data()
    data['output'] = {'until_altitude': 60000.0, 'points': 50}
    return data


def _mutated(data, path, value=KeyError):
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
        vehicle_from_mapping(_mutated(_vehicle_data(), path, value))


def test_good_vehicle_loads_and_tables_interpolate():
    v = vehicle_from_mapping(_vehicle_data())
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
        case_from_mapping(_mutated(_case_data(), path, value), tmp_path)


def test_bad_straight_path_and_files(tmp_path):
    data = _case_data()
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


def _cli():
    exe = Path(sys.executable).with_name('yaw-predictor')
    if exe.exists():
        return [str(exe)]
    found = shutil.which('yaw-predictor')
    return [found] if found else [sys.executable, '-m', 'yaw_predictor.apps.cli']


def _start(args, cwd):
    return subprocess.Popen(_cli() + args, cwd=cwd, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)


def _read_csv(path):
    with open(path, newline='', encoding='utf-8') as f:
        rows = list(csv.reader(f))
    return rows[0], rows[1:]


def test_cli_bad_files_exit_2_with_one_line(tmp_path):
    """Subprocesses: exit 2, one stderr line naming the problem, no traceback, no CSV."""
    bad = {
        'unknown_key.yaml': (_mutated(_case_data(), ('vehicle', 'colour'), 'red'), 'colour'),
        'negative_mass.yaml': (_mutated(_case_data(), ('vehicle', 'mass'), -1.0), 'mass'),
    }
    for name, (data, _) in bad.items():
        (tmp_path / name).write_text(yaml.safe_dump(data), encoding='utf-8')
    (tmp_path / 'syntax.yaml').write_text('vehicle: {mass: [1,\n', encoding='utf-8')
    expect = {name: key for name, (_, key) in bad.items()}
    expect['syntax.yaml'] = 'not valid YAML'
    procs = {name: _start(['predict', name, '-o', f'{name}.csv'], tmp_path)
             for name in expect}
    for name, proc in procs.items():
        out, err = proc.communicate(timeout=120)
        lines = err.strip('\n').split('\n')
        assert proc.returncode == 2, (name, out, err)
        assert len(lines) == 1 and 'Traceback' not in err, (name, err)
        assert expect[name] in lines[0] and lines[0].startswith('yaw-predictor: error:')
        assert not (tmp_path / f'{name}.csv').exists()


def test_cli_default_case_wkb_and_exact(tmp_path):
    """Exit 0, spec columns, `points` rows, no NaN; exact agrees with WKB (module doc)."""
    procs = {m: _start(['predict', '-o', f'{m}.csv', '--method', m, '-q'], tmp_path)
             for m in ('wkb', 'exact')}
    cols = {}
    for method, proc in procs.items():
        out, err = proc.communicate(timeout=300)
        assert proc.returncode == 0, err
        assert 'Traceback' not in err
        header, rows = _read_csv(tmp_path / f'{method}.csv')
        assert all(c in header for c in SPEC_COLUMNS), header
        assert len(rows) == load_case(default_case_path()).points
        assert all(len(r) == len(header) for r in rows)
        table = {name: [r[header.index(name)] for r in rows] for name in SPEC_COLUMNS}
        for name in SPEC_COLUMNS[:-1]:
            values = np.array([float(x) for x in table[name]])   # '' would raise here
            assert np.all(np.isfinite(values)), name
            cols[method, name] = values
        assert set(table['regime']) <= {'convergent', 'divergent', 'non-oscillatory'}
    wkb_xi = cols['wkb', 'beta_rad'] + 1j * cols['wkb', 'alpha_rad']
    exact_xi = cols['exact', 'beta_rad'] + 1j * cols['exact', 'alpha_rad']
    assert not np.allclose(wkb_xi, exact_xi, rtol=0, atol=1e-12)   # really two methods
    err = np.abs(wkb_xi - exact_xi) / cols['exact', 'yaw_upper_rad']
    dm = cols['wkb', 'wkb_delta_max']
    assert np.count_nonzero(dm < 1e-2) > 100
    assert np.max(err[dm < 1e-2]) < 0.02
    # The initial condition is the case's: alpha = 2 deg, beta = 0.
    assert exact_xi[0] == pytest.approx(1j * math.radians(2.0), abs=1e-9)
    assert np.all(cols['exact', 'yaw_lower_rad'] <= np.abs(exact_xi) * (1 + 1e-9))
    assert np.all(np.abs(exact_xi) <= cols['exact', 'yaw_upper_rad'] * (1 + 1e-9))
