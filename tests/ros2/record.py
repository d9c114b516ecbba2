#!/usr/bin/env python3
"""The suite's ROS 2 watcher: records /robotN/odom, /tf, /clock and the separation errors from
the ROS 2 bridge into a JSON file, until SECONDS pass or IDLE seconds pass without a message
after the first. Prints "ready" once subscribed.

    record.py OUT.json ROBOTS SECONDS IDLE
"""

import json
import math
import sys
import time

import rclpy
from nav_msgs.msg import Odometry
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy, qos_profile_sensor_data
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from tf2_msgs.msg import TFMessage


def ns(stamp):
    return stamp.sec * 1_000_000_000 + stamp.nanosec


def main():
    out, robots, seconds, idle = sys.argv[1], int(sys.argv[2]), float(sys.argv[3]), float(sys.argv[4])
    rclpy.init()
    node = Node("suite_recorder")
    got = {"odom": {str(i): [] for i in range(1, robots + 1)}, "tf": [], "clock": [], "errors": []}
    last = [None]
    marked = [False]

    def seen():
        last[0] = time.monotonic()
        # Once every robot's odom has come: the test may count ticks from here (out + ".seen").
        if not marked[0] and all(got["odom"][str(i)] for i in range(1, robots + 1)):
            marked[0] = True
            open(out + ".seen", "w").close()

    def odom(i):
        def cb(m):
            q = m.pose.pose.orientation
            got["odom"][str(i)].append({
                "stamp_ns": ns(m.header.stamp), "frame": m.header.frame_id, "child": m.child_frame_id,
                "x": m.pose.pose.position.x, "y": m.pose.pose.position.y, "yaw": 2.0 * math.atan2(q.z, q.w),
                "v": m.twist.twist.linear.x, "w": m.twist.twist.angular.z,
                "cov": list(m.pose.covariance),
            })
            seen()
        return cb

    reliable = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE)
    for i in range(1, robots + 1):
        node.create_subscription(Odometry, f"/robot{i}/odom", odom(i), reliable)
    node.create_subscription(TFMessage, "/tf", lambda m: (got["tf"].append(
        {"stamp_ns": ns(m.transforms[0].header.stamp) if m.transforms else -1,
         "children": [t.child_frame_id for t in m.transforms],
         "xy": [[t.transform.translation.x, t.transform.translation.y] for t in m.transforms]}), seen()), reliable)
    # Best effort, as rclpy's TimeSource subscribes: it matches the bridge's reliable writer.
    node.create_subscription(Clock, "/clock", lambda m: (got["clock"].append(ns(m.clock)), seen()), qos_profile_sensor_data)
    node.create_subscription(JointState, "/formation/separation_errors", lambda m: (got["errors"].append(
        {"stamp_ns": ns(m.header.stamp), "name": list(m.name), "e": list(m.position), "d": list(m.velocity)}), seen()),
        reliable)
    print("ready", flush=True)
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        rclpy.spin_once(node, timeout_sec=0.05)
        if last[0] is not None and time.monotonic() - last[0] > idle:
            break
    with open(out, "w") as f:
        json.dump(got, f)
    node.destroy_node()
    rclpy.shutdown()


if __name__ == "__main__":
    main()
