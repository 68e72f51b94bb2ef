# Copyright 2026 The yaw_predictor authors
# SPDX-License-Identifier: Apache-2.0
"""
A ROS_DOMAIN_ID for each test session that no parallel session on this machine holds.

Each domain id d has a lock file LOCK_DIR/yaw_predictor_ros_domain_<d>.lock; a session
takes the first id whose file it can flock exclusively, and keeps the lock open until it
exits (the kernel releases it even if the process is killed). flock locks belong to the
open file, not the process: two allocations in one process exclude each other as two
processes do. The ids are 1..101: 0..101 is the range the ROS 2 docs ("About Domain
ID") call safe on Linux with the default ports, and 0 is left to people's own shells.
"""

import fcntl
import os

FIRST_ID, LAST_ID = 1, 101
LOCK_DIR = '/tmp'


class DomainsExhausted(RuntimeError):
    """Raised when every domain id of the range is held by another session."""


class DomainLease:
    """A held domain id: `id`; release() (or the process's exit) frees it."""

    def __init__(self, domain_id, fd, path):
        self.id, self._fd, self.path = domain_id, fd, path

    def release(self):
        if self._fd is not None:
            os.close(self._fd)   # closing the last descriptor drops the flock
            self._fd = None

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.release()


def lock_path(domain_id, lock_dir=LOCK_DIR):
    return os.path.join(lock_dir, f'yaw_predictor_ros_domain_{domain_id}.lock')


def _open(path):
    # Read-only is enough for flock; O_CREAT only when absent, since a sticky /tmp
    # (fs.protected_regular) refuses O_CREAT on another user's existing file.
    try:
        return os.open(path, os.O_RDONLY | os.O_CLOEXEC)
    except FileNotFoundError:
        fd = os.open(path, os.O_RDONLY | os.O_CREAT | os.O_CLOEXEC, 0o666)
        try:
            os.fchmod(fd, 0o666)   # other users' sessions can open it too
        except OSError:
            pass
        return fd


def allocate(first=FIRST_ID, last=LAST_ID, lock_dir=LOCK_DIR):
    """Return a DomainLease on the lowest free id in first..last; DomainsExhausted if none."""
    for domain_id in range(first, last + 1):
        path = lock_path(domain_id, lock_dir)
        try:
            fd = _open(path)
        except OSError:
            continue   # unreadable: someone else's, treat as held
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            os.close(fd)
            continue
        return DomainLease(domain_id, fd, path)
    raise DomainsExhausted(f'every ROS domain id {first}..{last} is held by another test '
                           f'session (lock files {lock_path("<id>", lock_dir)})')
