import time, rclpy
from rclpy.node import Node
from tf2_msgs.msg import TFMessage
from geometry_msgs.msg import TransformStamped
rclpy.init(); node = Node("tf_pub"); pub = node.create_publisher(TFMessage, "/tf", 100)
end = time.monotonic() + 10
while pub.get_subscription_count() == 0 and time.monotonic() < end: rclpy.spin_once(node, timeout_sec=0.05)
for k in range(20):
    m = TFMessage(); t = TransformStamped(); t.header.frame_id = "odom"; t.child_frame_id = "robot1/base_link"; t.transform.rotation.w = 1.0
    m.transforms = [t]; pub.publish(m); time.sleep(0.05)
time.sleep(0.5)
