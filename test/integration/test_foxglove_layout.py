# Copyright 2026 The yaw_predictor authors
# SPDX-License-Identifier: Apache-2.0
"""
config/foxglove_layout.json against a real recording of the node.

The layout is Foxglove's "Import from file" JSON: configById, globalVariables, userNodes
and layout, the mosaic tree of panel ids ("Plot!yawbounds" and so on). Each panel id in
the tree has a config and each config is in the tree.

Every message path of every panel (Plot series, Raw Messages and Table topicPath, the
diagnostics panels' topicToRender) is parsed with the subset of Foxglove's message path
grammar the layout uses: /topic, .field, [n] and [a:b] slices, {field=="value"} filters
and one final .@modifier. A Plot series whose value is a number is a reference line, not
a path. The only modifier allowed is .@norm (the Euclidean norm of a vector object,
Foxglove 2.x): its path must end on a Vector3 whose z is 0 on every message, so that
the norm is |xi| = hypot(beta, alpha). Any other modifier fails the test.

The recording is made as a user makes one: `yaw-predictor demo --short` (the node and
the simulator over DDS, ~20 s here, ~35 s when the engines compile first), in the
session's ROS domain (conftest's ros_domain.allocate(); the subprocess inherits
ROS_DOMAIN_ID and ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST). YAW_PREDICTOR_LAYOUT_RECORDING
names an existing recording to check instead. It is read with rosbags' AnyReader; each
path's topic must be in it and the path must resolve on its decoded messages: every
field name is a field of the message type, and a Plot series gives a number on at least
one message (a numeric string counts: Foxglove's Plot converts it, as for the critical
altitude, which /diagnostics carries as text).
"""

import dataclasses
import json
import math
import os
from pathlib import Path
import re
import subprocess
import sys

import pytest
from rosbags.highlevel import AnyReader

REPO = Path(__file__).resolve().parents[2]
LAYOUT = REPO / 'config' / 'foxglove_layout.json'
EXE = Path(sys.executable).parent / 'yaw-predictor'
PANEL_TYPES = {'Plot', 'DiagnosticSummary', 'DiagnosticStatusPanel', 'RawMessages', 'Table'}
DIAGNOSTIC_TYPE = 'diagnostic_msgs/msg/DiagnosticArray'
STATUS_NAME = 'yaw_predictor: stability'
MODIFIERS = {'norm'}   # the only math modifier the layout may use (see the docstring)

_TOPIC = re.compile(r'(/[A-Za-z0-9_]+)+')
_NAME = re.compile(r'\.([A-Za-z0-9_]+)')
_SLICE = re.compile(r'\[(-?\d*)(:?)(-?\d*)\]')
_FILTER = re.compile(r'\{([A-Za-z0-9_]+(?:\.[A-Za-z0-9_]+)*)==("[^"]*"|\'[^\']*\'|-?\d+|'
                     r'true|false)\}')
_MODIFIER = re.compile(r'\.@([A-Za-z0-9_]+)$')


class PathError(AssertionError):
    """A message path that does not parse or does not resolve on the recording."""


def load_layout(path=LAYOUT):
    """Return the layout JSON at path as a dict."""
    with open(path, encoding='utf-8') as f:
        return json.load(f)


def leaf_ids(node):
    """Return the panel ids of a mosaic tree, in order; fail on a malformed node."""
    if isinstance(node, str):
        return [node]
    assert isinstance(node, dict), f'mosaic node is neither an id nor a split: {node!r}'
    assert node.get('direction') in ('row', 'column'), node
    assert 0 <= node.get('splitPercentage', 50) <= 100, node
    return leaf_ids(node['first']) + leaf_ids(node['second'])


def parse_path(text):
    """Parse a message path into (topic, parts, modifier); parts are tuples by kind."""
    m = _TOPIC.match(text)
    if not m:
        raise PathError(f'{text!r}: no topic name')
    topic, rest, parts = m.group(0), text[m.end():], []
    mod = _MODIFIER.search(rest)
    modifier = mod.group(1) if mod else None
    if mod:
        rest = rest[:mod.start()]
    while rest:
        for kind, regex in (('name', _NAME), ('slice', _SLICE), ('filter', _FILTER)):
            m = regex.match(rest)
            if m:
                break
        else:
            raise PathError(f'{text!r}: cannot parse {rest!r}')
        if kind == 'name':
            parts.append(('name', m.group(1)))
        elif kind == 'slice':
            start, colon, end = m.groups()
            if not colon:   # [n]: one element
                if not start:
                    raise PathError(f'{text!r}: empty index')
                parts.append(('index', int(start)))
            else:
                parts.append(('slice', int(start) if start else 0,
                              int(end) if end else None))
        else:
            field, value = m.groups()
            if value[0] in '"\'':
                value = value[1:-1]
            elif value in ('true', 'false'):
                value = value == 'true'
            else:
                value = int(value)
            parts.append(('filter', field.split('.'), value))
        rest = rest[m.end():]
    return topic, parts, modifier


def _field(obj, name, text):
    """Return field name of a decoded message; PathError if the type has no such field."""
    if not dataclasses.is_dataclass(obj):
        raise PathError(f'{text!r}: .{name} on a {type(obj).__name__}, not a message')
    names = {f.name for f in dataclasses.fields(obj) if not f.name.startswith('__')}
    if name not in names:
        raise PathError(f'{text!r}: {obj.__msgtype__} has no field {name!r} '
                        f'(fields: {", ".join(sorted(names))})')
    return getattr(obj, name)


def _sequence(value, text):
    """Return value as a list; PathError if it is not an array field."""
    if isinstance(value, (str, bytes)) or not hasattr(value, '__len__'):
        raise PathError(f'{text!r}: indexing a {type(value).__name__}, not an array')
    return list(value)


def resolve(message, parts, text):
    """Return the values a parsed path selects on one decoded message (a list)."""
    values = [message]
    for part in parts:
        out = []
        for v in values:
            if part[0] == 'name':
                out.append(_field(v, part[1], text))
            elif part[0] == 'index':
                seq = _sequence(v, text)
                if -len(seq) <= part[1] < len(seq):
                    out.append(seq[part[1]])
            elif part[0] == 'slice':
                out.extend(_sequence(v, text)[part[1]:part[2]])
            else:   # a filter keeps the values (after a slice: the items) that match
                key = v
                for name in part[1]:
                    key = _field(key, name, text)
                if key == part[2]:
                    out.append(v)
        values = out
    return values


def _number(value):
    """Return value as Foxglove's Plot reads it (numbers, bools, numeric text) or None."""
    if isinstance(value, (bool, int, float)):
        return float(value)
    if isinstance(value, str):
        try:
            x = float(value)
        except ValueError:
            return None
        return x if math.isfinite(x) else None
    try:
        return float(value)   # numpy scalars
    except (TypeError, ValueError):
        return None


def apply_modifier(modifier, value, text):
    """Return the number .@modifier makes of value; PathError for another modifier."""
    if modifier not in MODIFIERS:
        raise PathError(f'{text!r}: modifier .@{modifier} is not one the layout may use '
                        f'({", ".join(sorted(MODIFIERS))})')
    xyz = [_number(_field(value, axis, text)) for axis in 'xyz']
    if None in xyz:
        raise PathError(f'{text!r}: .@norm of a value without numeric x, y, z')
    if xyz[2] != 0.0:
        raise PathError(f'{text!r}: z = {xyz[2]} is not 0: the norm is not hypot(x, y)')
    return math.hypot(*xyz)


def layout_paths(layout):
    """Return (panel id, path, numeric) for every message path of every panel config."""
    out = []
    for panel_id, config in layout['configById'].items():
        kind = panel_id.split('!', 1)[0]
        if kind == 'Plot':
            assert config.get('xAxisVal', 'timestamp') == 'timestamp', panel_id
            for series in config['paths']:
                assert {'value', 'enabled', 'timestampMethod'} <= set(series), series
                assert series['timestampMethod'] in ('receiveTime', 'headerStamp'), series
                if _number(series['value']) is None:   # a number is a reference line
                    out.append((panel_id, series['value'], True))
            if config.get('xAxisPath'):
                out.append((panel_id, config['xAxisPath']['value'], True))
        elif kind in ('RawMessages', 'Table'):
            out.append((panel_id, config['topicPath'], False))
            if config.get('diffEnabled'):
                out.append((panel_id, config['diffTopicPath'], False))
        else:
            out.append((panel_id, config['topicToRender'], False))
    return out


class Recording:
    """A recording read once with rosbags: its topic types and decoded messages."""

    def __init__(self, path):
        self.path = Path(path)
        self._messages = {}
        with AnyReader([self.path]) as reader:
            self.types = {c.topic: c.msgtype for c in reader.connections}

    def messages(self, topic):
        """Return every decoded message of topic (cached)."""
        if topic not in self._messages:
            with AnyReader([self.path]) as reader:
                cons = [c for c in reader.connections if c.topic == topic]
                self._messages[topic] = [reader.deserialize(raw, c.msgtype)
                                         for c, _, raw in reader.messages(connections=cons)]
        return self._messages[topic]


def check_path(recording, text, numeric):
    """Check that text resolves on the recording; return how many values it gave."""
    topic, parts, modifier = parse_path(text)
    if topic not in recording.types:
        raise PathError(f'{text!r}: topic {topic} is not in {recording.path.name} '
                        f'(topics: {", ".join(sorted(recording.types))})')
    messages = recording.messages(topic)
    if not messages:
        raise PathError(f'{text!r}: no message on {topic}')
    found = 0
    for message in messages:   # every message: a field missing on any of them fails
        for value in resolve(message, parts, text):
            if modifier is not None:
                value = apply_modifier(modifier, value, text)
            if not numeric or _number(value) is not None:
                found += 1
    if not found:
        raise PathError(f'{text!r}: resolves to no {"number" if numeric else "value"} on '
                        f'any of the {len(messages)} messages of {topic}')
    return found


def _make_recording(directory):
    """Record a short flight with `yaw-predictor demo --short`; return the MCAP path."""
    assert os.environ.get('ROS_DOMAIN_ID'), 'conftest sets the session ROS domain'
    env = dict(os.environ, MPLBACKEND='Agg')
    p = subprocess.run([str(EXE), 'demo', '--short', '-o', str(directory)],
                       capture_output=True, text=True, timeout=240, env=env)
    assert p.returncode == 0, p.stdout[-3000:] + p.stderr[-3000:]
    (path,) = sorted(Path(directory).glob('flight-*.mcap'))
    return path


@pytest.fixture(scope='module')
def recording(tmp_path_factory):
    """Return the Recording the layout is checked against (made once per module)."""
    given = os.environ.get('YAW_PREDICTOR_LAYOUT_RECORDING')
    path = Path(given) if given else _make_recording(tmp_path_factory.mktemp('layout_rec'))
    return Recording(path)


@pytest.fixture(scope='module')
def layout():
    """Return the layout JSON of config/."""
    return load_layout()


def test_layout_structure(layout):
    """Check the top-level keys and that tree and configs hold the same panel ids."""
    assert {'configById', 'globalVariables', 'userNodes', 'layout'} <= set(layout)
    assert layout['userNodes'] == {} and isinstance(layout['globalVariables'], dict)
    ids = leaf_ids(layout['layout'])
    assert len(ids) == len(set(ids)), f'a panel id appears twice: {ids}'
    assert set(ids) == set(layout['configById']), (
        f'in the tree without a config: {sorted(set(ids) - set(layout["configById"]))}; '
        f'configs not in the tree: {sorted(set(layout["configById"]) - set(ids))}')
    for panel_id in ids:
        kind, _, suffix = panel_id.partition('!')
        assert kind in PANEL_TYPES and suffix, panel_id


def test_parser_reads_the_syntax_the_layout_uses():
    """Parse a path with a filter, an index, a slice and a modifier."""
    topic, parts, modifier = parse_path(
        '/a/b.status[:]{name=="x: y [m]"}.values[0].v[1:3].w.@norm')
    assert topic == '/a/b' and modifier == 'norm'
    assert parts == [('name', 'status'), ('slice', 0, None), ('filter', ['name'], 'x: y [m]'),
                     ('name', 'values'), ('index', 0), ('name', 'v'), ('slice', 1, 3),
                     ('name', 'w')]
    with pytest.raises(PathError):
        parse_path('/a.b[x]')


@pytest.mark.slow
def test_every_layout_path_resolves_on_a_node_recording(layout, recording):
    """Check each panel's topic and fields against the decoded messages of a recording."""
    paths = layout_paths(layout)
    failures = []
    for panel_id, text, numeric in paths:
        try:
            check_path(recording, text, numeric)
        except PathError as e:
            failures.append(f'{panel_id}: {e}')
    assert not failures, '\n'.join(failures)
    topics = {parse_path(text)[0] for _, text, _ in paths}   # every output and input shown
    assert {'/yaw_measured', '/altitude', '/diagnostics', '/yaw_predictor_node/yaw_bounds',
            '/yaw_predictor_node/yaw_bounds_confidence', '/yaw_predictor_node/modal_frequencies',
            '/yaw_predictor_node/forecast'} <= topics


@pytest.mark.slow
def test_diagnostics_panels_select_the_node_status(layout, recording):
    """Check the diagnostics panels' topic type and the status they pin and select."""
    statuses = {(s.hardware_id, s.name) for m in recording.messages('/diagnostics')
                for s in m.status}
    assert any(name == STATUS_NAME for _, name in statuses), statuses
    for panel_id, config in layout['configById'].items():
        kind = panel_id.split('!', 1)[0]
        if kind == 'DiagnosticSummary':
            assert recording.types[config['topicToRender']] == DIAGNOSTIC_TYPE
            for pinned in config.get('pinnedIds', []):
                assert pinned.startswith('|') and pinned.endswith('|'), pinned
                assert tuple(pinned[1:-1].split('|')) in statuses, (pinned, statuses)
        elif kind == 'DiagnosticStatusPanel':
            assert recording.types[config['topicToRender']] == DIAGNOSTIC_TYPE
            selected = (config['selectedHardwareId'], config['selectedName'])
            assert selected in statuses and selected[1] == STATUS_NAME, (selected, statuses)


@pytest.mark.slow
@pytest.mark.parametrize('text', [
    '/yaw_predictor_node/yaw_bound.vector.x',                # topic misspelled
    '/yaw_predictor_node/yaw_bounds.vectr.x',                # field misspelled
    '/yaw_predictor_node/yaw_bounds.vector.w',               # no such leaf
    '/yaw_predictor_node/yaw_bounds.vector.x.@abs',          # a modifier the layout may not use
    '/altitude.point.z[0]',                                  # index into a number
    '/diagnostics.status[:]{name=="yaw_predictor: stability"}.values[:]'
    '{key=="critical altitude [km]"}.value',                 # filter that matches nothing
    '/diagnostics.status[:]{nam=="yaw_predictor: stability"}.level',   # filter field
])
def test_checker_rejects_a_misspelled_path(recording, text):
    """Check that a wrong topic, field, index, filter or modifier fails the check."""
    with pytest.raises(PathError):
        check_path(recording, text, numeric=True)
