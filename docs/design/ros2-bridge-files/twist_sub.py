"""Receive geometry_msgs/Twist on TOPIC until N arrive or TIMEOUT s pass; print count and latency."""
import sys, time
import rclpy
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy
from geometry_msgs.msg import Twist

def main():
    topic, n, timeout = sys.argv[1], int(sys.argv[2]), float(sys.argv[3])
    rclpy.init()
    node = Node("twist_sub")
    lat, seen = [], set()
    def cb(m):
        lat.append(time.time() - m.angular.z); seen.add(int(m.linear.x))
    node.create_subscription(Twist, topic, cb, QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE))
    end = time.monotonic() + timeout
    while len(seen) < n and time.monotonic() < end:
        rclpy.spin_once(node, timeout_sec=0.1)
    lat.sort()
    p50 = lat[len(lat)//2]*1e3 if lat else float("nan")
    p99 = lat[min(len(lat)-1, int(len(lat)*0.99))]*1e3 if lat else float("nan")
    print(f"received {len(seen)} of {n}; p50 {p50:.2f} ms p99 {p99:.2f} ms")
    node.destroy_node(); rclpy.shutdown()
    sys.exit(0 if len(seen) == n else 1)

if __name__ == "__main__":
    main()
