"""Publish N geometry_msgs/Twist at RATE Hz on TOPIC, after waiting (bounded) for a matched subscriber."""
import sys, time
import rclpy
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy, HistoryPolicy, DurabilityPolicy
from geometry_msgs.msg import Twist

def main():
    topic, n, rate = sys.argv[1], int(sys.argv[2]), float(sys.argv[3])
    rclpy.init()
    node = Node("twist_pub")
    qos = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE,
                     history=HistoryPolicy.KEEP_LAST, durability=DurabilityPolicy.VOLATILE)
    pub = node.create_publisher(Twist, topic, qos)
    deadline = time.monotonic() + 10.0
    while pub.get_subscription_count() == 0:          # discovery match, bounded
        if time.monotonic() > deadline:
            print("no subscriber matched in 10 s", file=sys.stderr); sys.exit(2)
        rclpy.spin_once(node, timeout_sec=0.05)
    for i in range(n):
        m = Twist(); m.linear.x = float(i); m.angular.z = time.time()   # send time in angular.z
        pub.publish(m)
        time.sleep(1.0 / rate)
    time.sleep(0.5)                                   # let reliable retransmits finish
    node.destroy_node(); rclpy.shutdown()

if __name__ == "__main__":
    main()
