# Copyright 2026 The yaw_predictor authors
# SPDX-License-Identifier: Apache-2.0
"""
Every command's bad input: exit 2, one stderr line `yaw-predictor: error: ...`, nothing written.

In-process through cli.main(argv) (capsys), each bad input of issue 14 and its neighbours:
outputs that are directories, lie under a file, or cannot be written (checked before the
work: no replay, simulation or map is run here), existing outputs without --force, files
that are not UTF-8, out-of-range numbers, a sweep too large for memory, a start of path
that map and predict both refuse. The tree of the test directory must be the same
afterwards (no file created, none changed). Then the real entry point as a subprocess
(no traceback), and --force replacing an output.
"""

import os
from pathlib import Path
import subprocess
import sys

from cli_checks import assert_refused
import pytest
import yaml

from yaw_predictor.apps import cli
from yaw_predictor.flight.case import default_case_path
from yaw_predictor.prediction.maps.sweep import MAX_CASES

VEHICLE = str(default_case_path().parent / 'sounding_rocket_9in.yaml')
# /sys refuses new files even to root (which passes os.access and chmod checks).
UNWRITABLE = '/sys/yaw_predictor_test'


def _case(**trajectory):
    traj = {'model': 'ballistic', 'altitude0': 8000.0, 'speed0': 1500.0,
            'gamma0_deg': 82.0, 'roll_rate0': 18.85}
    traj.update(trajectory)
    return {'vehicle': VEHICLE, 'atmosphere': {'model': 'us76'}, 'trajectory': traj,
            'initial_yaw': {'alpha_deg': 2.0},
            'output': {'until_altitude': 12000.0, 'points': 20}}


@pytest.fixture
def tree(tmp_path, monkeypatch):
    """Make a working directory with a case, files and directories to collide with."""
    monkeypatch.chdir(tmp_path)
    monkeypatch.setenv('MPLBACKEND', 'Agg')
    Path('case.yaml').write_text(yaml.safe_dump(_case()), encoding='utf-8')
    Path('deep.yaml').write_text(yaml.safe_dump(_case(altitude0=-1e6)), encoding='utf-8')
    Path('down.yaml').write_text(yaml.safe_dump(_case(gamma0_deg=-90.0)), encoding='utf-8')
    Path('text.yaml').write_text(yaml.safe_dump(_case()).replace(
        'altitude0: 8000.0', "altitude0: '-1.0e6'"), encoding='utf-8')
    Path('latin1.yaml').write_bytes('name: Zürich\n'.encode('latin-1')
                                    + yaml.safe_dump(_case()).encode())
    Path('vehicle_latin1.yaml').write_bytes(b'# \xe9\n' + Path(VEHICLE).read_bytes())
    Path('a_file').write_text('not a directory\n')
    Path('a_dir').mkdir()
    Path('old.csv').write_text('old\n')
    Path('old.mcap').write_bytes(b'old')
    Path('flight.mcap').write_bytes(b'never read: the outputs are refused first')
    for d, name in (('done_map', 'map.csv'), ('done_report', 'metrics.json'),
                    ('done_identify', 'identify.json'), ('done_demo', 'nodes.log')):
        Path(d).mkdir()
        (Path(d) / name).write_text('old\n')
    return tmp_path


BAD = [
    # predict
    (['predict', 'case.yaml', '-o', 'a_dir'], ['a_dir', 'is a directory']),
    (['predict', 'case.yaml', '-o', 'a_file/p.csv'], ['a_file/p.csv', 'under', 'a_file']),
    (['predict', 'case.yaml', '-o', f'{UNWRITABLE}/p.csv'], ['-o', 'cannot write']),
    (['predict', 'case.yaml', '-o', 'p.csv', '--plot', f'{UNWRITABLE}/p.png'],
     ['--plot', 'cannot write']),
    (['predict', 'case.yaml', '-o', 'p.csv', '--plot', 'a_file/p.png'], ['--plot', 'under']),
    (['predict', 'case.yaml', '-o', 'p.csv', '--plot', 'p.xyz'], ['--plot', 'xyz']),
    (['predict', 'case.yaml', '-o', 'p.png', '--plot', 'p.png'], ['--plot', 'same file']),
    (['predict', 'case.yaml', '-o', 'old.csv'], ['old.csv', 'exists', '--force']),
    (['predict', 'latin1.yaml', '-o', 'p.csv'], ['latin1.yaml', 'UTF-8']),
    (['predict', 'deep.yaml', '-o', 'p.csv'], ['trajectory.altitude0', 'ground']),
    (['predict', 'down.yaml', '-o', 'p.csv'], ['trajectory.gamma0_deg', 'ascents']),
    (['predict', 'text.yaml', '-o', 'p.csv'], ['trajectory.altitude0', '1.0e+6']),
    (['predict', 'absent.yaml', '-o', 'p.csv'], ['absent.yaml', 'cannot read']),
    (['predict', 'case.yaml', '--method', 'guess'], ['--method', 'guess']),
    # simulate
    (['simulate', 'case.yaml', '-o', 'a_dir'], ['a_dir', 'is a directory']),
    (['simulate', 'case.yaml', '-o', 'a_file/f.mcap'], ['under', 'a_file']),
    (['simulate', 'case.yaml', '-o', f'{UNWRITABLE}/f.mcap'], ['cannot write']),
    (['simulate', 'case.yaml', '-o', 'old.mcap'], ['old.mcap', 'exists']),
    (['simulate', 'case.yaml', '-o', 'f.mcap', '--seed', '-1'], ['--seed', '-1']),
    (['simulate', 'case.yaml', '-o', 'f.mcap', '--seed', 'abc'], ['--seed', 'abc']),
    (['simulate', 'latin1.yaml', '-o', 'f.mcap'], ['latin1.yaml', 'UTF-8']),
    # map
    (['map', 'case.yaml', '--sweep', 'roll_rate=1:10:1000000000', '-o', 'm'],
     ['roll_rate', '1e+09 cases', 'GB', str(MAX_CASES)]),
    (['map', 'case.yaml', '--sweep', 'roll_rate=1:10:1001', '--sweep',
      'CM_alpha=-30:-5:1001', '-o', 'm'], ['roll_rate (1001) x CM_alpha (1001)', 'GB']),
    (['map', 'case.yaml', '--sweep', 'roll_rate=-1e308:1e308:3', '-o', 'm'],
     ['roll_rate', 'not all finite']),
    (['map', 'case.yaml', '--sweep', 'roll_rate=0:inf:3', '-o', 'm'], ['roll_rate', 'finite']),
    (['map', 'case.yaml', '--sweep', 'altitude0=-1e6:5000:3', '-o', 'm'],
     ['--sweep altitude0', 'ground']),
    (['map', 'case.yaml', '--sweep', 'gamma_deg=-90:80:3', '-o', 'm'],
     ['--sweep gamma_deg', 'ascents']),
    (['map', 'case.yaml', '--sweep', 'roll_rate=1:10:3', '-o', 'a_file'], ['is a file']),
    (['map', 'case.yaml', '--sweep', 'roll_rate=1:10:3', '-o', 'a_file/m'], ['under']),
    (['map', 'case.yaml', '--sweep', 'roll_rate=1:10:3', '-o', f'{UNWRITABLE}/m'],
     ['cannot write']),
    (['map', 'case.yaml', '--sweep', 'roll_rate=1:10:3', '-o', 'done_map'],
     ['map.csv exists']),
    (['map', 'case.yaml', '--sweep', 'roll_rate=1:10:3', '--points', '2', '-o', 'm'],
     ['--points']),
    # replay
    (['replay', 'flight.mcap', '--report', 'a_file'], ['--report', 'is a file']),
    (['replay', 'flight.mcap', '--report', 'a_file/r'], ['--report', 'under']),
    (['replay', 'flight.mcap', '--report', f'{UNWRITABLE}/r'], ['--report', 'cannot write']),
    (['replay', 'flight.mcap', '--report', 'done_report'], ['metrics.json exists']),
    (['replay', 'flight.mcap', '--report', 'r', '--initial-yaw-deg', 'nan'],
     ['--initial-yaw-deg', 'nan']),
    (['replay', 'flight.mcap', '--report', 'r', '--fit-window', 'inf'], ['--fit-window']),
    (['replay', 'flight.mcap', '--report', 'r', '--fit-window', '-1'], ['--fit-window']),
    (['replay', 'flight.mcap', '--report', 'r', '--vehicle', 'vehicle_latin1.yaml'],
     ['vehicle_latin1.yaml', 'UTF-8']),
    (['replay', 'absent.mcap', '--report', 'r'], ['absent.mcap']),
    (['replay', 'a_dir', '--report', 'r'], ['a_dir', 'not a file']),
    (['replay', 'flight.mcap'], ['--report']),
    (['replay', 'flight.mcap', '--live', '--rate', '0'], ['--rate']),
    # identify
    (['identify', 'flight.mcap', '-o', 'a_file'], ['is a file']),
    (['identify', 'flight.mcap', '-o', f'{UNWRITABLE}/i'], ['cannot write']),
    (['identify', 'flight.mcap', '-o', 'done_identify'], ['identify.json exists']),
    (['identify', 'flight.mcap', '-o', 'i', '--fit', 'D,X'], ['--fit', 'D,X']),
    (['identify', 'flight.mcap', '-o', 'i', '--window', '0:nan'], ['--window']),
    # demo
    (['demo', '-o', 'a_file'], ['is a file']),
    (['demo', '-o', f'{UNWRITABLE}/d'], ['cannot write']),
    (['demo', '-o', 'done_demo'], ['nodes.log exists']),
    (['demo', '-o', 'd', '--rate', '0'], ['--rate']),
    (['demo', '-o', 'd', '--rate', 'inf'], ['--rate']),
    # the command line itself
    (['frobnicate'], ['frobnicate']),
    ([], ['command']),
]


@pytest.mark.parametrize('argv, words', BAD, ids=[' '.join(a) or 'nothing' for a, _ in BAD])
def test_bad_input_exits_2_with_one_line_and_writes_nothing(tree, capsys, argv, words):
    assert_refused(argv, capsys, tree, words)
    assert not Path(UNWRITABLE).exists()


def test_entry_point_prints_one_line_no_traceback(tree):
    """The installed script, as a user runs it: the same one line, exit 2."""
    exe = Path(sys.executable).with_name('yaw-predictor')
    cmd = [str(exe)] if exe.exists() else [sys.executable, '-m', 'yaw_predictor.apps.cli']
    for argv, word in ((['simulate', 'case.yaml', '--seed', '-1'], '--seed'),
                       (['predict', 'latin1.yaml'], 'UTF-8'),
                       (['map', 'case.yaml', '--sweep', 'roll_rate=-1e308:1e308:3'],
                        'finite')):
        p = subprocess.run(cmd + argv, capture_output=True, text=True, timeout=120,
                           env=dict(os.environ, MPLBACKEND='Agg'))
        assert p.returncode == 2, p.stderr
        assert p.stderr.count('\n') == 1 and 'Traceback' not in p.stderr, p.stderr
        assert p.stderr.startswith('yaw-predictor: error: ') and word in p.stderr
    assert not Path('out').exists()


def test_existing_output_is_replaced_only_with_force(tree, capsys):
    """Second run refused (old file intact), --force replaces it: the rule `make run` uses."""
    assert cli.main(['predict', 'case.yaml', '-o', 'old.csv', '-q']) == 2
    assert Path('old.csv').read_text() == 'old\n'
    assert cli.main(['predict', 'case.yaml', '-o', 'old.csv', '-q', '--force']) == 0
    rows = Path('old.csv').read_text().splitlines()
    assert rows[0].startswith('s_m,') and len(rows) == 1 + 20
    # The same again with --force, as `make run` twice does.
    assert cli.main(['predict', 'case.yaml', '-o', 'old.csv', '-q', '--force']) == 0
    assert len(Path('old.csv').read_text().splitlines()) == 21
    capsys.readouterr()


def test_help_exits_0(capsys):
    assert cli.main(['predict', '--help']) == 0
    assert '--force' in capsys.readouterr().out
