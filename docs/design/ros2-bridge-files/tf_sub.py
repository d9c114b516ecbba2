import sys, time, rclpy
from rclpy.node import Node
from tf2_msgs.msg import TFMessage
rclpy.init(); node = Node("tf_sub"); got = []
node.create_subscription(TFMessage, "/tf", lambda m: got.append(m), 100)
end = time.monotonic() + float(sys.argv[1])
while len(got) < 20 and time.monotonic() < end: rclpy.spin_once(node, timeout_sec=0.05)
print("cross-process /tf: got", len(got)); sys.exit(0 if len(got) == 20 else 1)
