# Copyright 2026 The yaw_predictor authors
# SPDX-License-Identifier: Apache-2.0
"""ros_wait.wait_for_matched over real DDS: returns once matched, fails naming the topic."""

import time

import pytest
import rclpy
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from ros_wait import subscription_on, unmatched, wait_for_matched
from std_msgs.msg import Float64


@pytest.fixture
def node():
    ctx = Context()
    rclpy.init(context=ctx)
    n = rclpy.create_node('ros_wait_test', context=ctx)
    yield n
    n.destroy_node()
    rclpy.shutdown(context=ctx)


def test_matched_both_ways_then_a_message_arrives(node):
    got = []
    sub = node.create_subscription(Float64, '/ros_wait_test/x', got.append, 10)
    pub = node.create_publisher(Float64, '/ros_wait_test/x', 10)
    ex = SingleThreadedExecutor(context=node.context)
    ex.add_node(node)
    wait_for_matched([pub, subscription_on(node, '/ros_wait_test/x')], timeout=30.0,
                     spin=ex.spin_once)
    assert unmatched([pub, sub]) == []
    # Matched means delivered: the first message is not lost to discovery.
    pub.publish(Float64(data=1.5))
    end = time.monotonic() + 30.0
    while not got and time.monotonic() < end:
        ex.spin_once(timeout_sec=0.05)
    assert [m.data for m in got] == [1.5]


def test_no_peer_fails_naming_the_endpoint_and_domain(node):
    pub = node.create_publisher(Float64, '/ros_wait_test/nobody', 10)
    t0 = time.monotonic()
    with pytest.raises(AssertionError, match=r'publisher /ros_wait_test/nobody: 0 of 1 '
                       r'matched') as e:
        wait_for_matched([pub], timeout=0.3)
    assert 0.3 <= time.monotonic() - t0 < 10.0
    assert 'ROS_DOMAIN_ID=' in str(e.value)
    with pytest.raises(LookupError, match='no subscription on /absent'):
        subscription_on(node, '/absent')


def test_ready_and_alive(node):
    pub = node.create_publisher(Float64, '/ros_wait_test/y', 10)
    node.create_subscription(Float64, '/ros_wait_test/y', lambda m: None, 10)
    wait_for_matched([pub], timeout=30.0)
    with pytest.raises(AssertionError, match='ready\\(\\) stayed false'):
        wait_for_matched([pub], timeout=0.3, ready=lambda: False)
    with pytest.raises(AssertionError, match='the peer ended'):
        wait_for_matched([node.create_publisher(Float64, '/ros_wait_test/z', 10)],
                         timeout=5.0, alive=lambda: False)
