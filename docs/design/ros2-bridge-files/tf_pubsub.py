"""rclpy on /tf with a tf2_msgs built locally from the .msg (rosidl generators of the registry's wheels + gcc)."""
import sys, time, threading
import rclpy
from rclpy.node import Node
from tf2_msgs.msg import TFMessage
from geometry_msgs.msg import TransformStamped
rclpy.init()
node = Node("tf_probe")
got = []
node.create_subscription(TFMessage, "/tf", lambda m: got.append(m), 100)
pub = node.create_publisher(TFMessage, "/tf", 100)
end = time.monotonic() + 5
while pub.get_subscription_count() == 0 and time.monotonic() < end:
    rclpy.spin_once(node, timeout_sec=0.05)
for k in range(20):
    m = TFMessage(); t = TransformStamped(); t.header.frame_id = "odom"; t.child_frame_id = "robot2/base_link"
    t.header.stamp.sec = k; t.transform.translation.x = 0.5 * k; t.transform.rotation.w = 1.0
    m.transforms = [t]; pub.publish(m)
    rclpy.spin_once(node, timeout_sec=0.05)
end = time.monotonic() + 2
while len(got) < 20 and time.monotonic() < end:
    rclpy.spin_once(node, timeout_sec=0.05)
print("got", len(got), "of 20; last x =", got[-1].transforms[0].transform.translation.x if got else None,
      "type:", node.get_topic_names_and_types())
