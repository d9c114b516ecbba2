#!/usr/bin/env python3
"""The suite's bad ROS 2 node: answers every sensing sample of robot ROBOT with a Twist whose
linear.x is VALUE (nan, or an absurd speed such as 1e6).

    nan_node.py ROBOT VALUE
"""

import sys

import rclpy
from geometry_msgs.msg import PoseStamped, Twist
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy


def main():
    robot, value = int(sys.argv[1]), float(sys.argv[2])
    rclpy.init()
    node = Node("suite_bad_node")
    qos = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
    pub = node.create_publisher(Twist, f"/robot{robot}/cmd_vel", qos)

    def answer(_m):
        t = Twist()
        t.linear.x = value
        pub.publish(t)

    node.create_subscription(PoseStamped, f"/robot{robot}/sensing/pose", answer, qos)
    try:
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        # A clean shutdown: Fast DDS removes the node's shared-memory segment.
        node.destroy_node()
        rclpy.try_shutdown()


if __name__ == "__main__":
    main()
