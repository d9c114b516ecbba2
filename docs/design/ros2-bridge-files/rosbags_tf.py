"""rosbags as a CDR oracle: TFMessage round trip, and Odometry bytes equal to rclpy's own serialization."""
import numpy as np
from rosbags.typesys import Stores, get_typestore
from rosbags.typesys.stores import ros2_jazzy  # noqa
print([s.name for s in Stores if "ROS2" in s.name])
ts = get_typestore(Stores.ROS2_JAZZY if not hasattr(Stores, "ROS2_KILTED") else Stores.ROS2_KILTED)
TF = ts.types["tf2_msgs/msg/TFMessage"]; TS = ts.types["geometry_msgs/msg/TransformStamped"]
H = ts.types["std_msgs/msg/Header"]; T = ts.types["builtin_interfaces/msg/Time"]
Tr = ts.types["geometry_msgs/msg/Transform"]; V = ts.types["geometry_msgs/msg/Vector3"]; Q = ts.types["geometry_msgs/msg/Quaternion"]
msg = TF(transforms=[TS(header=H(stamp=T(sec=1, nanosec=50_000_000), frame_id="odom"), child_frame_id=f"robot{i}/base_link",
                        transform=Tr(translation=V(x=float(i), y=2.0, z=0.0), rotation=Q(x=0.0, y=0.0, z=0.0, w=1.0))) for i in (1, 2, 3)])
raw = ts.serialize_cdr(msg, "tf2_msgs/msg/TFMessage")
back = ts.deserialize_cdr(raw, "tf2_msgs/msg/TFMessage")
print("TFMessage bytes", len(raw), raw[:4].hex(), [t.child_frame_id for t in back.transforms], back.transforms[2].transform.translation.x)
# Odometry: rosbags vs rclpy
from rclpy.serialization import serialize_message
from nav_msgs.msg import Odometry
o = Odometry(); o.header.stamp.sec = 3; o.header.stamp.nanosec = 7; o.header.frame_id = "odom"; o.child_frame_id = "robot2/base_link"
o.pose.pose.position.x = 1.25; o.pose.pose.orientation.z = 0.5; o.pose.pose.orientation.w = 0.8660254037844386; o.twist.twist.linear.x = 0.5
a = serialize_message(o)
Od = ts.types["nav_msgs/msg/Odometry"]
b = ts.deserialize_cdr(a, "nav_msgs/msg/Odometry")
c = ts.serialize_cdr(b, "nav_msgs/msg/Odometry")
print("Odometry rclpy bytes", len(a), "rosbags re-encode identical:", bytes(c) == bytes(a), b.child_frame_id, b.pose.pose.position.x)
a, c = bytes(a), bytes(c)
print(len(a), len(c), [i for i in range(min(len(a), len(c))) if a[i] != c[i]][:10], a[:4].hex(), c[:4].hex())
