# Copyright 2026 The yaw_predictor authors
# SPDX-License-Identifier: Apache-2.0
"""
Full ``ros2msg`` schema texts and RIHS01 type hashes of the installed messages.

Type hashes are rosbags' (``Typestore.hash_rihs01``, the REP-2011 hash rosidl writes
beside each ``.msg`` and rosbag2 stores as ``topic_type_hash``), computed from the
installed definition, so that a definition recorded in a file can be hashed the same
way (:func:`definition_hash`) and compared.

The definition text is built here, not by rosbags: rosbags' ``generate_msgdef``
writes its own normalised form (comments dropped, dependencies in another order),
while a recording should hold what ``ros2 bag record`` writes. That is laid out byte
for byte as rosbag2 (Jazzy) does it in
``rosbag2_cpp/message_definitions/local_message_definition_source.cpp``:
the top-level ``.msg`` file as installed, then for every dependency, found
recursively, de-duplicated and visited in sorted order, a newline, a line of 80
``=``, ``MSG: <pkg>/<Type>`` (the name as the field spells it, the current
package put in front of a bare name) and that type's ``.msg`` text.
``builtin_interfaces/Time`` is expanded like any other type.

The ``.msg`` files come from the package's share directory: first the ament index
(``AMENT_PREFIX_PATH``), then the prefix that holds the Python package (the PyPI
ROS wheels install ``<prefix>/lib/pythonX.Y/site-packages/<pkg>`` beside
``<prefix>/share/<pkg>/msg/*.msg``), then ``sys.prefix``.
"""

import functools
import importlib
import importlib.util
import os
from pathlib import Path
import re
import sys
from typing import List, Optional, Tuple

SEPARATOR = '=' * 80

# The primitive types rosbag2 never expands (same list as rosbag2's PRIMITIVE_TYPES).
PRIMITIVE_TYPES = frozenset((
    'bool', 'byte', 'char', 'float32', 'float64', 'int8', 'uint8', 'int16', 'uint16',
    'int32', 'uint32', 'int64', 'uint64', 'string'))

# rosbag2's regexes: a type name 'pkg/Type' or 'pkg/msg/Type', and the field type at the
# start of a .msg line ('foo_msgs/Bar' in 'foo_msgs/Bar[] bar').
_TYPENAME_RE = re.compile(r'^([a-zA-Z0-9_]+)/(?:msg/)?([a-zA-Z0-9_]+)$')
_FIELD_TYPE_RE = re.compile(r'(?:^|\n)\s*([a-zA-Z0-9_/]+)(?:\[[^\]]*\])?\s+')


class DefinitionNotFoundError(LookupError):
    """No installed ``.msg`` definition was found for a message type."""


def split_type_name(type_name: str) -> Tuple[str, str]:
    """Return (package, Type) of 'pkg/msg/Type' or 'pkg/Type'; ValueError otherwise."""
    match = _TYPENAME_RE.match(type_name)
    if not match:
        raise ValueError(
            'message type name %r is not of the form pkg/msg/Type' % (type_name,))
    return match.group(1), match.group(2)


def full_type_name(type_name: str) -> str:
    """Return the 'pkg/msg/Type' form of 'pkg/Type' or 'pkg/msg/Type'."""
    package, name = split_type_name(type_name)
    return '%s/msg/%s' % (package, name)


def type_name_of(message) -> str:
    """
    Return 'pkg/msg/Type' of a generated ROS 2 message instance or class.

    The generated Python classes live in ``<pkg>.msg._<module>``.
    """
    cls = message if isinstance(message, type) else type(message)
    parts = cls.__module__.split('.')
    if len(parts) < 2 or parts[1] != 'msg':
        raise ValueError('%r is not a generated ROS 2 message class' % (cls,))
    return '%s/msg/%s' % (parts[0], cls.__name__)


@functools.lru_cache(maxsize=None)
def message_class(type_name: str):
    """Import and return the generated Python class of 'pkg/msg/Type'."""
    package, name = split_type_name(type_name)
    try:
        module = importlib.import_module(package + '.msg')
        return getattr(module, name)
    except (ImportError, AttributeError) as err:
        raise DefinitionNotFoundError(
            'message type %s is not installed (%s)' % (full_type_name(type_name), err)
        ) from None


def _candidate_share_dirs(package: str) -> List[Path]:
    out: List[Path] = []
    if os.environ.get('AMENT_PREFIX_PATH'):
        try:
            from ament_index_python.packages import get_package_share_directory
            out.append(Path(get_package_share_directory(package)))
        except Exception:  # noqa: B902 - not found there, or the index is broken
            pass
    try:
        spec = importlib.util.find_spec(package)
    except (ImportError, ValueError):
        spec = None
    locations = []
    if spec is not None:
        if spec.origin and spec.origin not in ('namespace', 'built-in'):
            locations.append(Path(spec.origin).parent)
        locations.extend(Path(p) for p in (spec.submodule_search_locations or ()))
    for location in locations:
        # <prefix>/lib/pythonX.Y/site-packages/<pkg> -> <prefix>/share/<pkg>
        for parent in location.parents:
            candidate = parent / 'share' / package
            if candidate.is_dir():
                out.append(candidate)
                break
    out.append(Path(sys.prefix) / 'share' / package)
    return out


@functools.lru_cache(maxsize=None)
def share_directory(package: str) -> Path:
    """Return the directory holding ``msg/*.msg`` of a package, or raise."""
    tried = []
    for candidate in _candidate_share_dirs(package):
        if (candidate / 'msg').is_dir():
            return candidate
        tried.append(str(candidate))
    raise DefinitionNotFoundError(
        'no message definitions for package %r: looked in %s (set AMENT_PREFIX_PATH or '
        'install the package)' % (package, ', '.join(tried) or 'nothing'))


@functools.lru_cache(maxsize=None)
def msg_file_text(type_name: str) -> str:
    """Return the text of the installed ``.msg`` file of a type, as it is on disk."""
    package, name = split_type_name(type_name)
    path = share_directory(package) / 'msg' / (name + '.msg')
    try:
        return path.read_text(encoding='utf-8')
    except OSError as err:
        raise DefinitionNotFoundError(
            'no .msg definition for %s: %s' % (full_type_name(type_name), err)) from None


def msg_dependencies(text: str, package: str) -> List[str]:
    """Return the sorted non-primitive field types of a ``.msg`` text, as rosbag2 finds them."""
    found = set()
    for match in _FIELD_TYPE_RE.finditer(text):
        field_type = match.group(1)
        if field_type in PRIMITIVE_TYPES:
            continue
        if '/' not in field_type:
            field_type = package + '/' + field_type
        found.add(field_type)
    return sorted(found)


@functools.lru_cache(maxsize=None)
def message_definition(type_name: str) -> str:
    """
    Return the full ``ros2msg`` definition of a type with every nested type once.

    Raises DefinitionNotFoundError when a definition (the type's or a dependency's)
    is not installed.
    """
    seen = set()

    def append(name: str, depth: int) -> str:
        if depth <= 0:
            raise DefinitionNotFoundError('recursion too deep resolving ' + type_name)
        package, _ = split_type_name(name)
        text = msg_file_text(name)
        parts = [text]
        for dep in msg_dependencies(text, package):
            key = full_type_name(dep)
            if key in seen:
                continue
            seen.add(key)
            parts.append('\n' + SEPARATOR + '\nMSG: ' + dep + '\n')
            parts.append(append(dep, depth - 1))
        return ''.join(parts)

    seen.add(full_type_name(type_name))
    return append(type_name, 50)


@functools.lru_cache(maxsize=None)
def definition_hash(type_name: str, text: str) -> Optional[str]:
    """
    Return the RIHS01 hash of a type from a full ``ros2msg`` definition text, or None.

    rosbags parses the text (the top-level type and its ``MSG:`` blocks) and hashes
    it; None when the text does not parse or lacks a dependency.
    """
    from rosbags.typesys import get_types_from_msg, get_typestore, Stores
    name = full_type_name(type_name)
    try:
        store = get_typestore(Stores.EMPTY)
        store.register(get_types_from_msg(text, name))
        return store.hash_rihs01(name)
    except Exception:  # noqa: B902 - whatever rosbags raises for a text it cannot use
        return None


@functools.lru_cache(maxsize=None)
def type_hash(type_name: str) -> Optional[str]:
    """Return the RIHS01 type hash of an installed type, or None when it is not installed."""
    try:
        text = message_definition(type_name)
    except (DefinitionNotFoundError, ValueError):
        return None
    return definition_hash(type_name, text)
