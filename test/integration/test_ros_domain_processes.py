# Copyright 2026 The yaw_predictor authors
# SPDX-License-Identifier: Apache-2.0
"""
The ROS domain allocator across processes: parallel sessions never share an id.

Processes started at once each allocate from the same lock directory and hold their
lease until their stdin closes; their ids must all differ, one too many finds the range
exhausted, and the id of a process killed with SIGKILL is free again (the kernel drops
its flock). Also: a subprocess of a test inherits the session's ROS_DOMAIN_ID.
"""

import os
from pathlib import Path
import signal
import subprocess
import sys

HERE = Path(__file__).resolve().parents[1]   # test/, where ros_domain.py lives
HOLDER = """
import sys
sys.path.insert(0, sys.argv[1])
from ros_domain import allocate, DomainsExhausted
try:
    lease = allocate(1, int(sys.argv[3]), sys.argv[2])
except DomainsExhausted as e:
    print('exhausted', e, flush=True)
    raise SystemExit(3)
print(lease.id, flush=True)
sys.stdin.read()   # held until the test closes stdin
"""


def _holders(lock_dir, n, last=101):
    procs = [subprocess.Popen([sys.executable, '-c', HOLDER, str(HERE), str(lock_dir),
                               str(last)], stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                              text=True) for _ in range(n)]
    return procs, [p.stdout.readline().strip() for p in procs]


def _end(procs):
    for p in procs:
        if p.poll() is None:
            p.stdin.close()
        p.wait(timeout=30)


def test_parallel_processes_get_distinct_ids(tmp_path):
    procs, ids = _holders(tmp_path, 8)
    try:
        assert all(i.isdigit() for i in ids), ids
        assert len(set(ids)) == 8, ids
        assert set(int(i) for i in ids) == set(range(1, 9))   # the lowest free ones
    finally:
        _end(procs)


def test_one_too_many_is_refused_and_a_killed_holder_frees_its_id(tmp_path):
    procs, ids = _holders(tmp_path, 3, last=3)
    try:
        assert sorted(ids) == ['1', '2', '3'], ids
        extra, (line,) = _holders(tmp_path, 1, last=3)
        extra[0].wait(timeout=30)
        assert extra[0].returncode == 3 and line.startswith('exhausted'), line
        victim = procs[ids.index('2')]
        os.kill(victim.pid, signal.SIGKILL)
        victim.wait(timeout=30)
        again, (line,) = _holders(tmp_path, 1, last=3)
        procs += again
        assert line == '2'
    finally:
        _end(procs)


def test_subprocesses_inherit_the_session_domain():
    out = subprocess.run([sys.executable, '-c',
                          'import os; print(os.environ["ROS_DOMAIN_ID"])'],
                         capture_output=True, text=True, timeout=60, check=True).stdout
    assert out.strip() == os.environ['ROS_DOMAIN_ID']
