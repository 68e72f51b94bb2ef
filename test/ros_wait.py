# Copyright 2026 The yaw_predictor authors
# SPDX-License-Identifier: Apache-2.0
"""
Wait for DDS discovery by matched endpoints, never by sleeping a guessed time.

wait_for_matched(endpoints) returns once every publisher has `count` matched
subscriptions (get_subscription_count) and every subscription `count` matched
publishers (get_publisher_count); otherwise it fails after `timeout` naming each
endpoint still short, its count and the ROS domain. Matching happens in the
middleware's own threads: `spin` (e.g. executor.spin_once) only keeps the test's
callbacks served while it waits.
"""

import os
import time


def _matched(endpoint):
    if hasattr(endpoint, 'get_subscription_count'):
        return 'publisher', endpoint.get_subscription_count()
    return 'subscription', endpoint.get_publisher_count()


def unmatched(endpoints, count=1):
    """Return 'publisher /topic: 0 of 1 matched' for each endpoint short of count."""
    out = []
    for e in endpoints:
        kind, n = _matched(e)
        if n < count:
            out.append(f'{kind} {e.topic_name}: {n} of {count} matched')
    return out


def wait_for_matched(endpoints, timeout=30.0, count=1, spin=None, ready=None, alive=None,
                     poll=0.01):
    """
    Wait until each endpoint has `count` matched peers, and ready() if given.

    spin(timeout_sec=...) is called between checks (default: a short pause);
    alive() -> bool (e.g. a process still running) fails the wait at once when false.
    Fails with AssertionError naming what is missing after `timeout` seconds.
    """
    endpoints = list(endpoints)
    end = time.monotonic() + timeout
    while True:
        missing = unmatched(endpoints, count)
        if not missing and (ready is None or ready()):
            return
        if alive is not None:
            assert alive(), 'the peer ended while waiting for discovery'
        if time.monotonic() > end:
            what = '; '.join(missing) if missing else 'matched, but ready() stayed false'
            raise AssertionError(f'not matched within {timeout:g} s '
                                 f'(ROS_DOMAIN_ID={os.environ.get("ROS_DOMAIN_ID")}): {what}')
        if spin is not None:
            spin(timeout_sec=poll)
        else:
            time.sleep(poll)


def subscription_on(node, topic):
    """Return `node`'s subscription on the fully qualified `topic`."""
    for s in node.subscriptions:
        if s.topic_name == topic:
            return s
    raise LookupError(f'{node.get_name()} has no subscription on {topic}')
