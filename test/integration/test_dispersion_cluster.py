# Copyright 2026 The yaw_predictor authors
# SPDX-License-Identifier: Apache-2.0
"""
`yaw-predictor dispersion --scheduler` on a real Dask cluster on this machine.

A `dask scheduler` and two `dask worker` processes (the venv's own entry points) on
free localhost ports; the test waits until both workers have registered (through a
distributed.Client, no sleep). The same seed must give byte-identical summary.json and
samples.csv in-process and on the cluster, with the chunks spread over both workers.
A scheduler that is not there is bad input: exit 2, one line.
"""

import os
from pathlib import Path
import socket
import subprocess
import sys

import pytest

from yaw_predictor.flight.case import default_case_path

BIN = Path(sys.executable).parent
SAMPLES = 9000    # three chunks of 4,096


def _free_port():
    with socket.socket() as s:
        s.bind(('127.0.0.1', 0))
        return s.getsockname()[1]


def _start(args, log):
    env = dict(os.environ, DASK_DISTRIBUTED__WORKER__DAEMON='False')
    return subprocess.Popen([str(BIN / 'dask')] + args, stdout=log, stderr=subprocess.STDOUT,
                            env=env, start_new_session=True)


@pytest.fixture
def cluster(tmp_path):
    from distributed import Client
    port = _free_port()
    address = f'tcp://127.0.0.1:{port}'
    log = open(tmp_path / 'cluster.log', 'w')
    procs = [_start(['scheduler', '--host', '127.0.0.1', '--port', str(port),
                     '--no-dashboard'], log)]
    try:
        for _ in range(2):
            procs.append(_start(['worker', address, '--nthreads', '1', '--no-nanny',
                                 '--no-dashboard', '--host', '127.0.0.1'], log))
        # Client() retries until the scheduler listens; then wait for both workers.
        with Client(address, timeout=60, set_as_default=False) as client:
            client.wait_for_workers(2, timeout=120)
            yield address, client
    finally:
        for p in procs[::-1]:
            p.terminate()
        for p in procs[::-1]:
            try:
                p.wait(timeout=20)
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait()
        log.close()


def _run(tmp_path, name, *extra):
    out = tmp_path / name
    r = subprocess.run([str(BIN / 'yaw-predictor'), 'dispersion', str(default_case_path()),
                        '--samples', str(SAMPLES), '--seed', '42', '--limit-deg', '2.5',
                        '--no-plots', '-o', str(out)] + list(extra),
                       capture_output=True, text=True, timeout=900)
    assert r.returncode == 0, r.stderr
    return out


def test_same_seed_same_result_locally_and_on_a_cluster(tmp_path, cluster):
    address, client = cluster
    local = _run(tmp_path, 'local')
    remote = _run(tmp_path, 'remote', '--scheduler', address)
    for name in ('summary.json', 'samples.csv'):
        assert (local / name).read_bytes() == (remote / name).read_bytes(), name
    # The chunks really ran on the cluster, on both workers.
    counts = client.run(lambda dask_worker: dask_worker.state.executed_count)
    assert len(counts) == 2
    assert all(c > 0 for c in counts.values()), counts


def test_no_scheduler_there_is_bad_input(tmp_path):
    port = _free_port()
    r = subprocess.run([str(BIN / 'yaw-predictor'), 'dispersion', '--samples', '10', '-o',
                        str(tmp_path / 'x'), '--scheduler', f'tcp://127.0.0.1:{port}'],
                       capture_output=True, text=True, timeout=300,
                       env=dict(os.environ, DASK_DISTRIBUTED__COMM__TIMEOUTS__CONNECT='3s'))
    assert r.returncode == 2, r.stderr
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith('yaw-predictor: error: --scheduler'), \
        r.stderr
