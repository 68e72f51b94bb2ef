# Copyright 2026 The yaw_predictor authors
# SPDX-License-Identifier: Apache-2.0
"""
The MCAP conformance files of foxglove/mcap, rebuilt from their JSON with mcap's records.

foxglove/mcap keeps the conformance inputs (``tests/conformance/data/<Name>/<variant>.mcap``)
in Git LFS; the JSON beside each lists the records a streamed reader must see. This
is the suite's generator (``tests/conformance/scripts/generate-inputs.ts``) in Python
on ``mcap.records``: from the JSON's input records and the variant's features it
writes the same bytes (the tests check each file's SHA-256 against the suite's LFS
pointer, so what is read is the conformance file itself).
"""

import struct
import zlib

from mcap.data_stream import RecordBuilder
from mcap.opcode import Opcode
from mcap.records import (Attachment, AttachmentIndex, Channel, Chunk, ChunkIndex, DataEnd,
                          Footer, Header, Message, MessageIndex, Metadata, MetadataIndex,
                          Schema, Statistics, SummaryOffset)

MAGIC = b'\x89MCAP0\r\n'
_PAD = b'\x01\xff\xff'   # what the suite's record builder appends with 'pad'
_UNPADDED = (Opcode.FOOTER, Opcode.MESSAGE, Opcode.CHUNK, Opcode.DATA_END)
_INT_FIELDS = {'id', 'schema_id', 'channel_id', 'sequence', 'log_time', 'publish_time',
               'create_time'}


def _value(name, value):
    if name == 'data':
        return bytes(int(b) for b in value)
    if name in _INT_FIELDS:
        return int(value)
    return value


def input_records(spec):
    """Return the test's input records (schemas, channels, messages, attachments, metadata)."""
    classes = {'Schema': Schema, 'Channel': Channel, 'Message': Message,
               'Attachment': Attachment, 'Metadata': Metadata}
    out = []
    for record in spec['records']:
        if record['type'] == 'DataEnd':
            break
        cls = classes.get(record['type'])
        if cls is not None:
            out.append(cls(**{k: _value(k, v) for k, v in record['fields']}))
    return out


def expected_messages(spec):
    """Return [(topic, log_time, publish_time, sequence, data)] of the JSON's messages."""
    channels = {}
    out = []
    for record in spec['records']:
        fields = {k: _value(k, v) for k, v in record['fields']}
        if record['type'] == 'Channel':
            channels[fields['id']] = fields['topic']
        elif record['type'] == 'Message':
            out.append((channels[fields['channel_id']], fields['log_time'],
                        fields['publish_time'], fields['sequence'], fields['data']))
    return out


def _bytes(record, pad=False):
    builder = RecordBuilder()
    record.write(builder)
    data = builder.end()
    if pad and data[0] not in _UNPADDED:
        data = data[:1] + struct.pack('<Q', len(data) - 9 + len(_PAD)) + data[9:] + _PAD
    return data


def generate(spec):
    """Return the bytes of the conformance file the JSON ``spec`` describes."""
    features = set(spec['meta']['variant']['features'])
    pad = 'pad' in features
    records = input_records(spec)
    out = bytearray(MAGIC)

    def write(record):
        offset = len(out)
        out.extend(_bytes(record, pad))
        return offset, len(out) - offset

    write(Header(profile='', library=''))
    chunked = 'ch' in features
    chunk = bytearray()
    indexes = {}                  # channel id -> [(log time, offset in chunk)]
    metadata_indexes, attachment_indexes, chunk_indexes = [], [], []
    counts = {}
    stats = dict(message_count=0, schema_count=0, channel_count=0, attachment_count=0,
                 metadata_count=0)
    start = end = None
    for record in records:
        if isinstance(record, Schema):
            stats['schema_count'] += 1
        elif isinstance(record, Channel):
            stats['channel_count'] += 1
            if chunked and 'mx' in features:
                indexes.setdefault(record.id, [])
        elif isinstance(record, Message):
            stats['message_count'] += 1
            counts[record.channel_id] = counts.get(record.channel_id, 0) + 1
            start = record.log_time if start is None else min(start, record.log_time)
            end = record.log_time if end is None else max(end, record.log_time)
            if chunked and 'mx' in features:
                indexes.setdefault(record.channel_id, []).append((record.log_time,
                                                                  len(chunk)))
        if isinstance(record, (Schema, Channel, Message)):
            if chunked:
                chunk.extend(_bytes(record))
            else:
                write(record)
        elif isinstance(record, Attachment):
            stats['attachment_count'] += 1
            offset, length = write(record)
            if 'ax' in features:
                attachment_indexes.append(AttachmentIndex(
                    offset=offset, length=length, log_time=record.log_time,
                    create_time=record.create_time, data_size=len(record.data),
                    name=record.name, media_type=record.media_type))
        elif isinstance(record, Metadata):
            stats['metadata_count'] += 1
            offset, length = write(record)
            if 'mdx' in features:
                metadata_indexes.append(MetadataIndex(offset=offset, length=length,
                                                      name=record.name))
    if chunked:
        first = min((r.log_time for r in records if isinstance(r, Message)), default=0)
        last = max((r.log_time for r in records if isinstance(r, Message)), default=0)
        data = bytes(chunk)
        chunk_at, chunk_length = write(Chunk(
            compression='', data=data, message_start_time=first, message_end_time=last,
            uncompressed_crc=zlib.crc32(data), uncompressed_size=len(data)))
        offsets, index_length = {}, 0
        for channel_id, entries in indexes.items():
            offsets[channel_id], length = write(MessageIndex(channel_id=channel_id,
                                                             records=entries))
            index_length += length
        if 'chx' in features:
            chunk_indexes.append(ChunkIndex(
                message_start_time=first, message_end_time=last, chunk_start_offset=chunk_at,
                chunk_length=chunk_length, message_index_offsets=offsets,
                message_index_length=index_length, compression='', compressed_size=len(data),
                uncompressed_size=len(data)))
    write(DataEnd(data_section_crc=zlib.crc32(out)))
    summary_start = len(out)
    groups = []

    def group(opcode, items):
        at = len(out)
        for item in items:
            write(item)
        if len(out) > at:
            groups.append(SummaryOffset(group_opcode=opcode, group_start=at,
                                        group_length=len(out) - at))

    group(Opcode.SCHEMA, [r for r in records if isinstance(r, Schema)]
          if 'rsh' in features else [])
    group(Opcode.CHANNEL, [r for r in records if isinstance(r, Channel)]
          if 'rch' in features else [])
    group(Opcode.STATISTICS, [Statistics(
        chunk_count=1 if chunked else 0, message_start_time=start or 0,
        message_end_time=end or 0, channel_message_counts=counts, **stats)]
        if 'st' in features else [])
    group(Opcode.METADATA_INDEX, metadata_indexes)
    group(Opcode.ATTACHMENT_INDEX, attachment_indexes)
    group(Opcode.CHUNK_INDEX, chunk_indexes)
    has_summary = len(out) != summary_start
    summary_offset_start = 0
    if 'sum' in features:
        summary_offset_start = len(out)
        order = (Opcode.SCHEMA, Opcode.CHANNEL, Opcode.STATISTICS, Opcode.METADATA_INDEX,
                 Opcode.ATTACHMENT_INDEX, Opcode.CHUNK_INDEX)
        for offset in sorted(groups, key=lambda g: order.index(g.group_opcode)):
            write(offset)
    footer_start = summary_start if has_summary else 0
    crc = zlib.crc32(bytes(out[summary_start:]))
    crc = zlib.crc32(struct.pack('<BQQQ', Opcode.FOOTER, 20, footer_start,
                                 summary_offset_start), crc)
    write(Footer(summary_start=footer_start, summary_offset_start=summary_offset_start,
                 summary_crc=crc))
    out.extend(MAGIC)
    return bytes(out)
