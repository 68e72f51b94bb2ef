# Copyright 2026 The yaw_predictor authors
# SPDX-License-Identifier: Apache-2.0
"""
The ROS domain allocator (test/ros_domain.py) in this process.

flock locks belong to the open file, so two allocations in one process exclude each
other exactly as two processes do (integration/test_ros_domain_processes.py checks
processes, and that the kernel frees the id of a killed one).
"""

import fcntl
import os

import pytest
from ros_domain import allocate, DomainsExhausted, FIRST_ID, LAST_ID, lock_path


def test_range_is_the_linux_safe_one_without_the_default():
    assert (FIRST_ID, LAST_ID) == (1, 101)


def test_two_allocations_never_share_an_id(tmp_path):
    with allocate(lock_dir=tmp_path) as a, allocate(lock_dir=tmp_path) as b:
        assert a.id != b.id
        assert {a.id, b.id} == {FIRST_ID, FIRST_ID + 1}
        with allocate(lock_dir=tmp_path) as c:
            assert c.id == FIRST_ID + 2
    # Released: the lowest id is free again.
    with allocate(lock_dir=tmp_path) as d:
        assert d.id == FIRST_ID


def test_released_id_is_taken_again_and_others_stay_held(tmp_path):
    a, b = allocate(lock_dir=tmp_path), allocate(lock_dir=tmp_path)
    a.release()
    a.release()   # twice is harmless
    with allocate(lock_dir=tmp_path) as c:
        assert c.id == a.id
        with allocate(lock_dir=tmp_path) as d:
            assert d.id not in (b.id, c.id)
    b.release()


def test_every_id_held_is_a_clear_error(tmp_path):
    with allocate(1, 2, tmp_path), allocate(1, 2, tmp_path):
        with pytest.raises(DomainsExhausted, match='every ROS domain id 1..2 is held'):
            allocate(1, 2, tmp_path)


def test_unreadable_lock_file_counts_as_held(tmp_path):
    # A lock file this user cannot open (another user's) is skipped, not an error. A
    # dangling link into a missing directory: open() fails even as root.
    os.symlink(tmp_path / 'absent' / 'x', lock_path(1, tmp_path))
    with allocate(1, 3, tmp_path) as a:
        assert a.id == 2


def test_this_session_holds_its_domain():
    # conftest.py allocated ROS_DOMAIN_ID for the session and keeps the lock.
    domain = int(os.environ['ROS_DOMAIN_ID'])
    assert FIRST_ID <= domain <= LAST_ID
    fd = os.open(lock_path(domain), os.O_RDONLY)
    try:
        with pytest.raises(BlockingIOError):
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    finally:
        os.close(fd)
