import sys
from rclpy.serialization import serialize_message, deserialize_message
from tf2_msgs.msg import TFMessage
from geometry_msgs.msg import TransformStamped
from rosbags.typesys import Stores, get_typestore
ts = get_typestore(Stores.ROS2_KILTED)
m = TFMessage(); t = TransformStamped(); t.header.frame_id = "odom"; t.child_frame_id = "robot2/base_link"
t.header.stamp.sec = 3; t.transform.translation.x = 1.5; t.transform.rotation.w = 1.0; m.transforms = [t, t]
raw = serialize_message(m)
d = ts.deserialize_cdr(raw, "tf2_msgs/msg/TFMessage")
print("rclpy->rosbags:", len(raw), [x.child_frame_id for x in d.transforms], d.transforms[1].transform.translation.x)
back = deserialize_message(bytes(ts.serialize_cdr(d, "tf2_msgs/msg/TFMessage")), TFMessage)
print("rosbags->rclpy:", back.transforms[0].header.frame_id, back.transforms[1].transform.rotation.w)
