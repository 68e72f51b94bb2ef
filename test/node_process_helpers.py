# Copyright 2026 The yaw_predictor authors
# SPDX-License-Identifier: Apache-2.0
"""Helpers for tests that drive yaw_predictor_node as a separate process."""

from ros_wait import subscription_on, wait_for_matched


def wait_for_node_process(ex, driver, proc, publishers, output_topic, ready=None,
                          timeout=120.0):
    """
    Spin `ex` until a node process has matched `publishers` and publishes output_topic.

    `driver` must subscribe to output_topic: that subscription's matched publisher is
    the node's. ready(): an extra condition (default none); fails at once if `proc` has
    exited; the node's output is in the failure. The timeout leaves room for a first
    start from a new install, which compiles the node's kernels before it subscribes.
    """
    def alive():
        if proc.poll() is None:
            return True
        raise AssertionError(f'the node exited ({proc.returncode}):\n{proc.communicate()[0]}')

    try:
        wait_for_matched(list(publishers) + [subscription_on(driver, output_topic)],
                         timeout=timeout, spin=ex.spin_once, ready=ready, alive=alive)
    except AssertionError as e:
        if proc.poll() is None:   # still up but unmatched: stop it to show its output
            proc.kill()
        raise AssertionError(f'{e}\nthe node said:\n{proc.communicate()[0]}') from None
