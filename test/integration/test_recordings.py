# Copyright 2026 The yaw_predictor authors
# SPDX-License-Identifier: Apache-2.0
"""
Every form of recording rosbag2 writes reads as the same flight as one MCAP file.

One short simulated flight (the embedded case to 20 km, low rates, velocity dropouts)
is written once as a single MCAP file by write_flight (the reference), and again with
rosbags' Writer (a real rosbag2 writer, no mocks) as bags of every kind: MCAP and
sqlite3 storage, zstd file, message and chunk compression, split into two files as
rosbag2 lays a split bag out, metadata.yaml versions 4 to 9, a Humble-style sqlite3 bag
without message definitions, bags that say Iron or Humble, bare .mcap and .db3 files,
the node recorder's split files, and a bag whose own definition of Vector3Stamped is
not the installed one. Each must give the reference's series bit for bit, replay to
its metrics, play the same messages live, and answer `info`.
"""

import copy
import json
import shutil
import sqlite3
import threading
import time

import numpy as np
import pytest
from rosbags.rosbag2 import Writer
from rosbags.rosbag2.enums import CompressionFormat, CompressionMode, StoragePlugin
from rosbags.typesys import get_types_from_msg, get_typestore, Stores
import yaml

from yaw_predictor.analysis.replay.offline import flight_metrics, predict_flight
from yaw_predictor.apps import cli
from yaw_predictor.environment.atmosphere import us76
from yaw_predictor.flight.case import case_from_mapping, default_case_path
from yaw_predictor.flight.simulation import simulate, SimulationConfig
from yaw_predictor.io import flight_io, recordings
from yaw_predictor.io.info import format_info, recording_info
from yaw_predictor.io.mcap.writer import McapRecorder
from yaw_predictor.io.messages import TOPIC_NAMES

JAZZY = get_typestore(Stores.ROS2_JAZZY)
V3S = 'geometry_msgs/msg/Vector3Stamped'
# A Vector3Stamped as no distro defines it: the bag's definition must be used.
CUSTOM_V3S = 'std_msgs/Header header\nuint8 quality\ngeometry_msgs/Vector3 vector\n'
PLUGINS = {'mcap': StoragePlugin.MCAP, 'sqlite3': StoragePlugin.SQLITE3}
MODES = {'': CompressionMode.NONE, 'file': CompressionMode.FILE,
         'message': CompressionMode.MESSAGE, 'storage': CompressionMode.STORAGE}


@pytest.fixture(scope='module')
def flight():
    data = yaml.safe_load(default_case_path().read_text())
    data['output']['until_altitude'] = 20000.0
    case = case_from_mapping(data, default_case_path().parent)
    cfg = SimulationConfig(rates_hz={'altitude': 10, 'velocity': 50, 'roll_rate': 100,
                                     'yaw_measured': 50}, dropout={'velocity': 0.05}, seed=1)
    return case, simulate(case, cfg)


@pytest.fixture(scope='module')
def bags(flight, tmp_path_factory):
    """Write the reference MCAP and every kind of bag; return {kind: path}."""
    d = tmp_path_factory.mktemp('bags')
    fl = flight[1]
    out = {'reference': flight_io.write_flight(fl, d / 'reference.mcap')}
    for storage in PLUGINS:
        for mode in MODES:
            if storage == 'sqlite3' and mode == 'storage':
                continue   # sqlite3 has no storage-side compression
            out[f'{storage} {mode or "none"}'] = _bag(fl, d / f'{storage}_{mode or "none"}',
                                                      storage, mode)
    out['split mcap'] = _split_bag(fl, d / 'split_mcap', 'mcap', '')
    out['split sqlite3 message'] = _split_bag(fl, d / 'split_sqlite3', 'sqlite3', 'message')
    out['split mcap file'] = _split_bag(fl, d / 'split_mcap_file', 'mcap', 'file')
    for version in (4, 5, 6, 7, 8):
        storage = 'mcap' if version % 2 else 'sqlite3'
        path = _bag(fl, d / f'v{version}', storage, '', version=8)
        _rewrite_metadata(path, lambda m, v=version: _downgrade(m, v))
        out[f'metadata v{version} {storage}'] = path
    out['humble sqlite3'] = _humble_sqlite(fl, d / 'humble')
    for distro in ('humble', 'iron'):
        path = _bag(fl, d / f'{distro}_mcap', 'mcap', '')
        _rewrite_metadata(path, lambda m, v=distro: m.update(ros_distro=v))
        out[f'{distro} mcap'] = path
    shutil.copy(out['sqlite3 none'] / 'sqlite3_none.db3', d / 'bare.db3')
    out['bare db3'] = d / 'bare.db3'
    shutil.copy(out['mcap none'] / 'mcap_none.mcap', d / 'bare_rosbags.mcap')
    out['bare mcap by rosbags'] = d / 'bare_rosbags.mcap'
    out['node parts'] = _node_parts(fl, d / 'parts' / 'rec.mcap')
    out['directory of parts'] = d / 'parts'
    out['recorded definition mcap'] = _bag(fl, d / 'custom_mcap', 'mcap', '', custom=True)
    out['recorded definition sqlite3'] = _bag(fl, d / 'custom_db3', 'sqlite3', '',
                                              custom=True)
    return out


def _custom_store():
    """Return a typestore whose Vector3Stamped carries an extra field (CUSTOM_V3S)."""
    store = get_typestore(Stores.EMPTY)
    defs = dict(JAZZY.fielddefs)
    defs.update(get_types_from_msg(CUSTOM_V3S, V3S))
    store.register({k: v for k, v in defs.items() if k not in store.fielddefs})
    return store


def _recustom(store, data):
    """Return the bytes of a Jazzy Vector3Stamped as the custom definition lays them out."""
    msg = JAZZY.deserialize_cdr(data, V3S)
    t = store.types
    out = t[V3S](header=t['std_msgs/msg/Header'](
        stamp=t['builtin_interfaces/msg/Time'](sec=msg.header.stamp.sec,
                                               nanosec=msg.header.stamp.nanosec),
        frame_id=msg.header.frame_id), quality=7,
        vector=t['geometry_msgs/msg/Vector3'](x=msg.vector.x, y=msg.vector.y,
                                              z=msg.vector.z))
    return bytes(store.serialize_cdr(out, V3S))


def _write(path, records, storage, mode, version=9, custom=False):
    w = Writer(path, version=version, storage_plugin=PLUGINS[storage])
    if mode:
        w.set_compression(MODES[mode], CompressionFormat.ZSTD)
    w.open()
    store = _custom_store() if custom else None
    conns = {}
    for key, name in TOPIC_NAMES.items():
        type_name = flight_io.TYPE_OF[key]
        if custom and type_name == V3S:
            msgdef, _ = store.generate_msgdef(V3S, ros_version=2)
            conns[key] = w.add_connection(name, type_name, msgdef=msgdef,
                                          rihs01=store.hash_rihs01(V3S))
        else:
            conns[key] = w.add_connection(name, type_name, typestore=JAZZY)
    for ns, key, data in records:
        if custom and flight_io.TYPE_OF[key] == V3S:
            data = _recustom(store, data)
        w.write(conns[key], ns, data)
    w.close()
    return path


def _bag(fl, path, storage, mode, version=9, custom=False):
    return _write(path, flight_io.flight_records(fl), storage, mode, version, custom)


def _metadata(path):
    return yaml.safe_load((path / 'metadata.yaml').read_text())['rosbag2_bagfile_information']


def _rewrite_metadata(path, change):
    meta = _metadata(path)
    change(meta)
    (path / 'metadata.yaml').write_text(yaml.safe_dump({'rosbag2_bagfile_information': meta}))


def _downgrade(meta, version):
    """Lay out rosbags' version-8 metadata as rosbag2 wrote `version` (the keys it had)."""
    meta['version'] = version
    if version < 8:
        meta.pop('ros_distro')
    if version < 7:
        for t in meta['topics_with_message_count']:
            t['topic_metadata'].pop('type_description_hash')
    if version < 6:
        meta.pop('custom_data')
    if version < 5:
        meta.pop('files')


def _split_bag(fl, path, storage, mode):
    """
    Write the flight as rosbag2 splits a bag: <name>_0, <name>_1 and one metadata.yaml.

    Each half is a real bag of rosbags' Writer; their storage files are laid out in one
    directory and the metadata joined (files, counts, span) as rosbag2 writes it.
    """
    records = list(flight_io.flight_records(fl))
    half = len(records) // 2
    path.mkdir()
    infos, names = [], []
    for i, part in enumerate((records[:half], records[half:])):
        tmp = path.parent / f'{path.name}_half{i}'
        _write(tmp, part, storage, mode)
        info = _metadata(tmp)
        src = tmp / info['relative_file_paths'][0]
        name = src.name.replace(tmp.name, f'{path.name}_{i}')
        src.rename(path / name)
        shutil.rmtree(tmp)
        infos.append(info)
        names.append(name)
    meta = copy.deepcopy(infos[0])
    start = min(i['starting_time']['nanoseconds_since_epoch'] for i in infos)
    end = max(i['starting_time']['nanoseconds_since_epoch'] + i['duration']['nanoseconds']
              for i in infos)
    meta.update(relative_file_paths=names, message_count=sum(i['message_count'] for i in infos),
                starting_time={'nanoseconds_since_epoch': start},
                duration={'nanoseconds': end - start},
                files=[dict(i['files'][0], path=n) for i, n in zip(infos, names)])
    for k, topic in enumerate(meta['topics_with_message_count']):
        topic['message_count'] = sum(i['topics_with_message_count'][k]['message_count']
                                     for i in infos)
    (path / 'metadata.yaml').write_text(yaml.safe_dump({'rosbag2_bagfile_information': meta}))
    return path


def _humble_sqlite(fl, path):
    """Return a bag as Humble writes it: metadata v5, sqlite3 schema 3, no definitions."""
    _bag(fl, path, 'sqlite3', '', version=8)
    _rewrite_metadata(path, lambda m: _downgrade(m, 5))
    con = sqlite3.connect(path / 'humble.db3')
    con.execute('DROP TABLE message_definitions')
    con.execute('UPDATE schema SET schema_version = 3, ros_distro = ?', ('humble',))
    con.commit()
    con.close()
    return path


def _node_parts(fl, path):
    """Record the flight as the node's recorder does, split into parts (rec_partN)."""
    from rclpy.qos import qos_profile_sensor_data

    path.parent.mkdir()
    rec = McapRecorder(path, chunk_size=8 << 10, split_bytes=32 << 10)
    for key, name in TOPIC_NAMES.items():
        rec.register_topic(name, flight_io.TYPE_OF[key], qos=qos_profile_sensor_data)
    for ns, key, data in flight_io.flight_records(fl):
        rec.write(TOPIC_NAMES[key], flight_io.TYPE_OF[key], data, ns, ns)
    status = rec.close()
    assert status.ok and len(status.paths) >= 2, status
    return path


KINDS = ['mcap none', 'mcap file', 'mcap message', 'mcap storage', 'sqlite3 none',
         'sqlite3 file', 'sqlite3 message', 'split mcap', 'split sqlite3 message',
         'split mcap file', 'metadata v4 sqlite3', 'metadata v5 mcap', 'metadata v6 sqlite3',
         'metadata v7 mcap', 'metadata v8 sqlite3', 'humble sqlite3', 'humble mcap',
         'iron mcap', 'bare db3', 'bare mcap by rosbags', 'node parts',
         'directory of parts', 'recorded definition mcap', 'recorded definition sqlite3']


def _assert_same(series, ref):
    assert sorted(series) == sorted(ref)
    for key in ref:
        np.testing.assert_array_equal(series[key].time, ref[key].time, err_msg=key)
        np.testing.assert_array_equal(series[key].values, ref[key].values, err_msg=key)


@pytest.fixture(scope='module')
def reference(flight, bags):
    case = flight[0]
    series, report = flight_io.read_flight(bags['reference'])
    assert report.complete
    return series, flight_metrics(series, predict_flight(series, case.vehicle, us76()))


@pytest.mark.parametrize('kind', KINDS)
def test_every_kind_replays_as_the_single_mcap(kind, flight, bags, reference):
    """The same series bit for bit, so the same replay metrics; info answers too."""
    ref_series, ref_metrics = reference
    series, report = flight_io.read_flight(bags[kind])
    assert report.complete, report.message
    _assert_same(series, ref_series)
    metrics = flight_metrics(series, predict_flight(series, flight[0].vehicle, us76()))
    assert json.dumps(metrics, sort_keys=True, default=float) == json.dumps(
        ref_metrics, sort_keys=True, default=float)
    rec = recordings.locate(bags[kind])
    found = recordings.scan(rec)
    want = 'recorded' if kind.startswith('recorded') else 'installed'
    assert found.definitions['velocity'] == want
    if rec.storage == 'mcap' and rec.metadata is not None:
        # Both readers of an MCAP bag: rosbags' and the project's give the same.
        _assert_same(flight_io.series_of(recordings.scan(rec, reader='rosbags')), ref_series)
    info = recording_info(rec)
    assert info.message_count == sum(len(s.time) for s in flight[1].series.values())
    for key, ser in ref_series.items():
        assert info.inputs[key].samples == len(ser.time)


def test_distro_and_typestore(bags):
    """The bag's distro picks the typestore; Humble's sqlite3 bag has no definitions."""
    assert recordings.scan(bags['humble sqlite3']).ros_distro == 'humble'
    assert recordings.scan(bags['iron mcap']).ros_distro == 'iron'
    assert recordings.scan(bags['iron mcap'], reader='rosbags').ros_distro == 'iron'
    store = recordings.typestore_for('humble', [])
    assert store.hash_rihs01(V3S) == JAZZY.hash_rihs01(V3S)


def test_split_bag_is_read_in_the_order_metadata_lists(bags):
    rec = recordings.locate(bags['split sqlite3 message'])
    assert [f.name for f in rec.files] == ['split_sqlite3_0.db3', 'split_sqlite3_1.db3']
    assert rec.compression == 'zstd (message)' and rec.reader == 'rosbags'
    _, report = flight_io.read_flight(rec)
    assert 'from 2 files' in report.message and 'sqlite3' in report.message
    parts = recordings.locate(bags['node parts'])
    assert [f.name for f in parts.files][:2] == ['rec.mcap', 'rec_part2.mcap']
    assert flight_io.read_flight(parts)[1].message.startswith(f'{len(parts.files)} files')


def test_cli_replay_of_a_bag_directory_matches_the_mcap(bags, tmp_path, capsys):
    """The whole `replay --report` on a split bag: the MCAP's metrics.json."""
    def metrics(path, out):
        assert cli.main(['replay', str(path), '--report', str(out), '-q']) == 0
        m = json.loads((out / 'metrics.json').read_text())
        m.pop('replay')
        return m, m.pop('recording')

    ref, _ = metrics(bags['reference'], tmp_path / 'ref')
    got, recording = metrics(bags['split sqlite3 message'], tmp_path / 'bag')
    assert got == ref
    assert recording['complete'] and 'from 2 files' in recording['read']
    capsys.readouterr()


def test_identify_reads_a_bag(bags, tmp_path, capsys):
    def fit(path, out):
        assert cli.main(['identify', str(path), '-o', str(out), '-q']) == 0
        return json.loads((out / 'identify.json').read_text())

    assert fit(bags['bare db3'], tmp_path / 'db3') == fit(bags['reference'], tmp_path / 'ref')
    capsys.readouterr()


@pytest.mark.parametrize('kind', ['split sqlite3 message', 'mcap message', 'node parts',
                                  'mcap file', 'humble sqlite3'])
def test_playback_gives_the_recorded_messages(kind, bags):
    """Play the same topics, types, bytes and times as the MCAP (replay --live's source)."""
    def played(path):
        with recordings.playback(path) as source:
            return source.types, list(source.messages()), source.report

    types, ref, _ = played(bags['reference'])
    got_types, got, report = played(bags[kind])
    assert got_types == types and report.complete, report.message
    assert [(t, bytes(d), ns) for t, d, ns in got] == [(t, bytes(d), ns) for t, d, ns in ref]


def test_live_replay_of_a_bag_publishes_it(bags, capsys):
    """`replay BAG --live` over DDS: a subscriber gets every recorded message."""
    import rclpy
    from rclpy.context import Context
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from rosgraph_msgs.msg import Clock

    from yaw_predictor.ros.live_replay import message_class

    bag = bags['split sqlite3 message']
    with recordings.playback(bags['reference']) as source:
        want = {}
        for topic, data, _ in source.messages():
            want.setdefault(topic, []).append(bytes(data))
        types = source.types
    ctx = Context()
    rclpy.init(context=ctx)
    try:
        node = rclpy.create_node('bag_sink', context=ctx)
        got = {t: [] for t in types}
        qos = QoSProfile(depth=10000, reliability=ReliabilityPolicy.RELIABLE)
        for topic, type_name in types.items():
            node.create_subscription(message_class(type_name), topic,
                                     lambda m, t=topic: got[t].append(bytes(m)), qos, raw=True)
        node.create_subscription(Clock, '/clock', lambda m: None, 10)
        ex = SingleThreadedExecutor(context=ctx)
        ex.add_node(node)
        spinner = threading.Thread(target=ex.spin, daemon=True)
        spinner.start()
        assert cli.main(['replay', str(bag), '--live', '--rate', '20']) == 0
        end = time.monotonic() + 30.0
        while any(len(got[t]) < len(want[t]) for t in want) and time.monotonic() < end:
            time.sleep(0.05)
        ex.shutdown()
        node.destroy_node()
    finally:
        rclpy.shutdown(context=ctx)
    assert got == want
    assert 'bag complete' in capsys.readouterr().out


def test_info_on_a_split_bag(bags, flight, capsys):
    assert cli.main(['info', str(bags['split sqlite3 message'])]) == 0
    out = capsys.readouterr().out
    fl = flight[1]
    total = sum(len(s.time) for s in fl.series.values())
    for text in ('Files:             split_sqlite3_0.db3', '                   '
                 'split_sqlite3_1.db3', 'Storage id:        sqlite3',
                 'Compression:       zstd (message)', f'Messages:          {total}',
                 'Metadata version:  9', 'Duration:', 'Start:', 'End:',
                 'Topic: /roll_rate | Type: std_msgs/msg/Float64 | Count: '
                 f'{len(fl.series["roll_rate"].time)} | Rate: 100 Hz',
                 'velocity     /velocity (geometry_msgs/msg/Vector3Stamped): '
                 f'{len(fl.series["velocity"].time)} samples', 'Status:            bag complete'):
        assert text in out, (text, out)
    t = fl.series['velocity'].time
    gap = float(np.max(np.diff(t)))
    assert gap > 0.03   # the dropouts
    assert f'largest gap {gap:.4f} s' in out


def test_info_names_an_unsupported_input_type(tmp_path, capsys):
    """Report in info what replay refuses; replay refuses it in one line."""
    from std_msgs.msg import String
    from rclpy.serialization import serialize_message

    w = Writer(tmp_path / 'b', version=9, storage_plugin=StoragePlugin.SQLITE3)
    w.open()
    c = w.add_connection('/altitude', 'std_msgs/msg/String', typestore=JAZZY)
    w.write(c, 10**9, serialize_message(String(data='high')))
    w.close()
    assert cli.main(['info', str(tmp_path / 'b')]) == 0
    out = capsys.readouterr().out
    assert 'altitude     /altitude (std_msgs/msg/String): type not supported' in out
    assert 'roll_rate    no topic /roll_rate: replay needs it' in out
    assert cli.main(['replay', str(tmp_path / 'b'), '--report', str(tmp_path / 'r')]) == 2
    err = capsys.readouterr().err.splitlines()
    assert len(err) == 1 and 'std_msgs/msg/String' in err[0]


def test_a_cut_file_of_a_split_bag_is_read_up_to_the_cut(bags, tmp_path, reference):
    bag = tmp_path / 'cut'
    shutil.copytree(bags['split mcap'], bag)
    second = bag / 'split_mcap_1.mcap'
    data = second.read_bytes()
    second.write_bytes(data[:len(data) // 2])
    series, report = flight_io.read_flight(bag)
    assert not report.complete and 'split_mcap_1.mcap' in report.message
    # rosbags' writer closes one chunk a file here: the first file whole, none of the cut.
    ref = reference[0]['roll_rate'].time
    got = series['roll_rate'].time
    assert 0 < len(got) < len(ref)
    np.testing.assert_array_equal(got, ref[:len(got)])
    # rosbags refuses the cut file; asked to read it anyway, the MCAP reader takes over.
    _assert_same(flight_io.series_of(recordings.scan(bag, reader='rosbags')), series)


def test_format_info_of_a_bare_mcap(bags):
    text = format_info(recording_info(bags['reference']))
    assert text.startswith('Files:             reference.mcap\n')
    assert 'Storage id:        mcap' in text and 'file complete' in text
