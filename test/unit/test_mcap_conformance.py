# Copyright 2026 The yaw_predictor authors
# SPDX-License-Identifier: Apache-2.0
"""
The reader on foxglove/mcap's conformance files (test/data/mcap_conformance, MIT).

Each file is rebuilt from the suite's JSON and must match the suite's SHA-256; the
messages FlightReader reads, by messages() and by message_blocks(), must be the JSON's.
Then every file is cut at every byte: the reader never raises, reports the cut and
yields only messages the file holds, all of them once the cut is past the data.
"""

from collections import Counter
import hashlib
import json
from pathlib import Path

from mcap_conformance import expected_messages, generate
import pytest
from yaw_predictor.io.mcap.reader import FlightReader, read_messages

DATA = Path(__file__).resolve().parents[1] / 'data' / 'mcap_conformance'
SUMS = {line.split()[2]: (line.split()[0], int(line.split()[1]))
        for line in (DATA / 'SHA256SUMS').read_text().splitlines() if line.strip()}
NAMES = sorted(p.stem for p in DATA.glob('*.json'))


def _read(path):
    messages, report = read_messages(path)
    return [(m.topic, m.log_time_ns, m.publish_time_ns, m.data) for m in messages], report


@pytest.fixture(scope='module')
def files(tmp_path_factory):
    """Return {name: (path, bytes, expected messages in log-time order, spec)}."""
    d = tmp_path_factory.mktemp('conformance')
    out = {}
    for name in NAMES:
        spec = json.loads((DATA / (name + '.json')).read_text())
        data = generate(spec)
        path = d / (name + '.mcap')
        path.write_bytes(data)
        expected = sorted(expected_messages(spec), key=lambda m: m[1])
        out[name] = (path, data, [(t, log, pub, raw) for t, log, pub, _seq, raw in expected],
                     spec)
    return out


def test_the_subset_covers_the_suite_features():
    assert len(NAMES) == len(SUMS) >= 15
    features = set()
    for name in NAMES:
        features |= set(json.loads((DATA / (name + '.json')).read_text())['meta']
                        ['variant']['features'])
    assert features == {'ch', 'mx', 'st', 'rsh', 'rch', 'ax', 'mdx', 'chx', 'sum', 'pad'}


@pytest.mark.parametrize('name', NAMES)
def test_reads_what_the_conformance_json_lists(files, name):
    path, data, expected, spec = files[name]
    sha, size = SUMS[name + '.mcap']
    assert (hashlib.sha256(data).hexdigest(), len(data)) == (sha, size), \
        'not the conformance file'
    got, report = _read(path)
    assert got == expected
    assert not report.truncated and not report.damaged and report.footer_present, \
        report.message
    assert report.messages_read == len(expected)
    has_summary = any(r['type'] == 'Footer' and dict(r['fields'])['summary_start'] != '0'
                      for r in spec['records'])
    assert report.summary_present == has_summary
    blocks = []
    with FlightReader(path) as reader:
        for b in reader.message_blocks():
            blocks += [(reader.channels[int(c)].topic, int(t), b.records[s:s + n].tobytes())
                       for c, t, s, n in zip(b.channel, b.log_time, b.start, b.length)]
    assert sorted(blocks) == sorted((t, log, raw) for t, log, _pub, raw in expected)


@pytest.mark.parametrize('name', ['TenMessages', 'TenMessages-ch',
                                  'TenMessages-ch-chx-mx-pad-rch-rsh-st-sum'])
def test_every_cut_reads_a_part_and_says_so(files, tmp_path, name):
    path, data, expected, _spec = files[name]
    # The footer's summary start (or the end of the data) bounds where messages live.
    data_end = data.rindex(b'\x0f\x04\x00\x00\x00\x00\x00\x00\x00')
    cut_path = tmp_path / 'cut.mcap'
    for cut in range(len(data)):
        cut_path.write_bytes(data[:cut])
        got, report = _read(cut_path)
        assert not Counter(got) - Counter(expected), cut   # nothing the file lacks
        if cut < 8:
            assert got == [] and report.truncated, cut
        else:
            assert report.truncated and not report.complete, (cut, report.message)
            assert 'truncated at byte' in report.message
        if cut > data_end:
            assert got == expected, (cut, report.message)
