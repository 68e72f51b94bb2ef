# Copyright 2026 The yaw_predictor authors
# SPDX-License-Identifier: Apache-2.0
"""
ChunkedWriter (the recorder's MCAP writer) against mcap-python's Writer.

The reference is the library's own writer, given the same records with the options
the recorder used it with: the two files must be the same bytes. mcap's reader
then reads ours with every CRC checked, through the summary (indexed) and without
it (the chunks in file order).
"""

import io
import random

from mcap.reader import make_reader
from mcap.stream_reader import StreamReader
from mcap.writer import CompressionType, IndexType, Writer
import pytest

from yaw_predictor.io.mcap.chunked_writer import ChunkedWriter


def _feed(writer, seed, n_messages, with_metadata=True):
    """Drive either writer with the same schemas, channels, messages and metadata."""
    rnd = random.Random(seed)
    writer.start(profile='ros2', library='test writer')
    if with_metadata:
        writer.add_metadata('rosbag2', {'serialized_metadata': 'version: 9'})
    s1 = writer.register_schema(name='pkg/msg/A', encoding='ros2msg', data=b'float64 x')
    c1 = writer.register_channel(topic='/a', message_encoding='cdr', schema_id=s1,
                                 metadata={'offered_qos_profiles': 'q'})
    t = 1_700_000_000_000_000_000
    channels = [c1]
    for k in range(n_messages):
        if k == n_messages // 3:   # a schema and a channel registered mid-stream
            s2 = writer.register_schema(name='pkg/msg/B', encoding='ros2msg', data=b'int8 y')
            channels.append(writer.register_channel(topic='/b', message_encoding='cdr',
                                                    schema_id=s2, metadata={}))
        # Mostly increasing times with some out of order, as a recorder can see.
        t += rnd.randint(-200_000, 1_000_000)
        data = bytes(rnd.getrandbits(8) for _ in range(rnd.randint(0, 120)))
        writer.add_message(channel_id=rnd.choice(channels), log_time=t, data=data,
                           publish_time=t - rnd.randint(0, 10_000), sequence=0)
        if k % 997 == 996:
            writer.flush()   # the recorder's timed chunk boundary
    if with_metadata:
        writer.add_metadata('rosbag2', {'serialized_metadata': 'final'})
    writer.finish()


def _reference(n_messages, seed, chunk_size, compression='', with_metadata=True):
    f = io.BytesIO()
    kinds = {'': CompressionType.NONE, 'zstd': CompressionType.ZSTD,
             'lz4': CompressionType.LZ4}
    w = Writer(f, chunk_size=chunk_size, compression=kinds[compression],
               index_types=IndexType.ALL, use_chunking=True, use_statistics=True,
               repeat_channels=True, repeat_schemas=True, enable_crcs=True)
    _feed(w, seed, n_messages, with_metadata)
    return f.getvalue()


def _ours(n_messages, seed, chunk_size, compression='', with_metadata=True):
    f = io.BytesIO()
    _feed(ChunkedWriter(f, chunk_size=chunk_size, compression=compression), seed,
          n_messages, with_metadata)
    return f.getvalue()


@pytest.mark.parametrize('n_messages,chunk_size,seed', [
    (0, 1 << 20, 1), (1, 1 << 20, 2), (2500, 1 << 20, 3), (2500, 4096, 4), (5000, 1024, 5)])
def test_bytes_identical_to_mcap_python(n_messages, chunk_size, seed):
    ours = _ours(n_messages, seed, chunk_size)
    assert ours == _reference(n_messages, seed, chunk_size)


def test_bytes_identical_without_metadata():
    assert _ours(300, 6, 4096, with_metadata=False) == \
        _reference(300, 6, 4096, with_metadata=False)


@pytest.mark.parametrize('compression', ['zstd', 'lz4'])
def test_compressed_chunks_read_back(compression):
    pytest.importorskip({'zstd': 'zstandard', 'lz4': 'lz4'}[compression])
    data = _ours(2000, 7, 4096, compression)
    assert data == _reference(2000, 7, 4096, compression)
    messages = list(make_reader(io.BytesIO(data), validate_crcs=True).iter_messages())
    assert len(messages) == 2000


def test_read_back_with_crcs_indexed_and_linear():
    data = _ours(3000, 8, 2048)
    reader = make_reader(io.BytesIO(data), validate_crcs=True)
    summary = reader.get_summary()
    assert summary.statistics.message_count == 3000
    assert summary.statistics.chunk_count == len(summary.chunk_indexes) > 3
    assert sum(summary.statistics.channel_message_counts.values()) == 3000
    indexed = [(c.id, m.log_time, m.data) for _, c, m in reader.iter_messages(
        log_time_order=False)]
    linear = []
    for record in StreamReader(io.BytesIO(data), skip_magic=False,
                               emit_chunks=False, validate_crcs=True).records:
        if type(record).__name__ == 'Message':
            linear.append((record.channel_id, record.log_time, record.data))
    assert indexed == linear
    assert len(linear) == 3000
    times = [t for _, t, _ in linear]
    assert summary.statistics.message_start_time == min(times)
    assert summary.statistics.message_end_time == max(times)


def test_unknown_compression_refused():
    with pytest.raises(ValueError, match='compression'):
        ChunkedWriter(io.BytesIO(), compression='gzip')
