# Copyright 2026 The yaw_predictor authors
# SPDX-License-Identifier: Apache-2.0
"""
Recordings that cannot be a flight: exit 2, one line naming the problem, nothing written.

For each command that reads a flight (replay --report, replay --live, identify, info),
in-process through cli.main as test_cli_errors.py does: directories that are not bags,
metadata.yaml files rosbag2 would not write or that list missing files, unknown
storage and compression, .db3 files that are damaged or not SQLite, compressed files
given bare or that do not decompress.
"""

from pathlib import Path

from cli_checks import assert_refused
import pytest
from rosbags.rosbag2 import Writer
from rosbags.rosbag2.enums import StoragePlugin
from rosbags.typesys import get_typestore, Stores
import yaml


def _meta(**info):
    base = {'version': 9, 'storage_identifier': 'mcap', 'relative_file_paths': ['b_0.mcap'],
            'duration': {'nanoseconds': 0}, 'starting_time': {'nanoseconds_since_epoch': 0},
            'message_count': 0, 'topics_with_message_count': [], 'compression_format': '',
            'compression_mode': ''}
    base.update(info)
    return yaml.safe_dump({'rosbag2_bagfile_information': base})


def _bag_dir(name, metadata, files=('b_0.mcap',)):
    d = Path(name)
    d.mkdir()
    (d / 'metadata.yaml').write_text(metadata)
    for f in files:
        (d / f).write_bytes(b'\x89MCAP0\r\n')


@pytest.fixture
def tree(tmp_path, monkeypatch):
    """Make a working directory of bad recordings (and one real .db3 to damage)."""
    monkeypatch.chdir(tmp_path)
    monkeypatch.setenv('MPLBACKEND', 'Agg')
    Path('empty').mkdir()
    Path('only_text').mkdir()
    (Path('only_text') / 'notes.txt').write_text('no bag here\n')
    _bag_dir('unknown_storage', _meta(storage_identifier='rosbag_v2'))
    _bag_dir('missing', _meta(relative_file_paths=['b_0.mcap', 'b_1.mcap']))
    _bag_dir('future', _meta(version=10))
    _bag_dir('lz4', _meta(compression_mode='file', compression_format='lz4'))
    _bag_dir('not_rosbag2', yaml.safe_dump({'something': 1}))
    _bag_dir('bad_yaml', 'rosbag2_bagfile_information: [unclosed\n')
    _bag_dir('bad_zstd', _meta(compression_mode='file', compression_format='zstd',
                               relative_file_paths=['b_0.mcap.zstd']), ('b_0.mcap.zstd',))
    Path('mixed').mkdir()
    (Path('mixed') / 'a.mcap').write_bytes(b'\x89MCAP0\r\n')
    (Path('mixed') / 'b.db3').write_bytes(b'SQLite format 3\x00')
    Path('zstd_only').mkdir()
    (Path('zstd_only') / 'b_0.mcap.zstd').write_bytes(b'\x28\xb5\x2f\xfd')
    Path('bare.mcap.zstd').write_bytes(b'\x28\xb5\x2f\xfd' + b'\x00' * 20)
    Path('junk.db3').write_bytes(b'this is not a database\n' * 10)
    Path('flight.bag').write_bytes(b'#ROSBAG V2.0\n' + bytes(range(256)) * 4)
    Path('corrupt.db3').write_bytes(b'SQLite format 3\x00' + bytes(range(256)) * 20)
    # A real sqlite3 bag cut in half.
    w = Writer(tmp_path / 'real', version=9, storage_plugin=StoragePlugin.SQLITE3)
    w.open()
    c = w.add_connection('/roll_rate', 'std_msgs/msg/Float64',
                         typestore=get_typestore(Stores.ROS2_JAZZY))
    for i in range(2000):
        w.write(c, 10**9 + i * 10**6, b'\x00\x01\x00\x00' + bytes(8))
    w.close()
    data = (tmp_path / 'real' / 'real.db3').read_bytes()
    Path('cut.db3').write_bytes(data[:len(data) // 2])
    return tmp_path


BAD = [
    ('empty', ['empty', 'not a file', 'no metadata.yaml', '.mcap or .db3']),
    ('only_text', ['only_text', 'no metadata.yaml']),
    ('absent_bag', ['absent_bag', 'no such file or directory']),
    ('unknown_storage', ['unknown_storage', "storage 'rosbag_v2' is not supported"]),
    ('missing', ['b_1.mcap', 'listed in metadata.yaml', 'missing']),
    ('future', ['metadata.yaml', 'version 10', 'not supported']),
    ('lz4', ["compression format 'lz4' is not supported"]),
    ('not_rosbag2', ['metadata.yaml', 'no rosbag2_bagfile_information']),
    ('bad_yaml', ['metadata.yaml', 'not a readable metadata file']),
    ('bad_zstd', ['b_0.mcap.zstd', 'does not decompress']),
    ('mixed', ['mixed', '.mcap and .db3']),
    ('zstd_only', ['zstd_only', 'compressed storage files', 'no metadata.yaml']),
    ('bare.mcap.zstd', ['bare.mcap.zstd', 'zstd-compressed', 'bag directory']),
    ('junk.db3', ['junk.db3', 'not an SQLite database']),
    ('flight.bag', ['flight.bag', 'not a recording', 'neither MCAP nor SQLite']),
    ('corrupt.db3', ['corrupt.db3', 'cannot read the bag', 'not a database']),
    ('cut.db3', ['cut.db3', 'cannot read the bag', 'malformed']),
]
COMMANDS = {'replay': ['replay', '{p}', '--report', 'rep'],
            'live': ['replay', '{p}', '--live'],
            'identify': ['identify', '{p}', '-o', 'ident'],
            'info': ['info', '{p}']}


@pytest.mark.parametrize('command', COMMANDS)
@pytest.mark.parametrize('path, words', BAD, ids=[p for p, _ in BAD])
def test_bad_recording_exits_2_with_one_line(tree, capsys, command, path, words):
    assert_refused([a.format(p=path) for a in COMMANDS[command]], capsys, tree, words)
