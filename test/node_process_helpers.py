# Copyright 2026 The yaw_predictor authors
# SPDX-License-Identifier: Apache-2.0
"""Helpers for tests that drive yaw_predictor_node as a separate process."""

import time


def wait_for_node_process(ex, driver, proc, publishers, output_topic, ready=None,
                          timeout=30.0):
    """
    Spin `ex` until a node process has matched `publishers` and publishes output_topic.

    ready(): an extra condition (default none); fails at once if `proc` has exited.
    """
    end = time.monotonic() + timeout
    while (min(p.get_subscription_count() for p in publishers) < 1
           or driver.count_publishers(output_topic) < 1 or (ready and not ready())):
        assert proc.poll() is None, proc.communicate()[0]
        assert time.monotonic() < end, 'the node did not come up'
        ex.spin_once(timeout_sec=0.05)
