#!/usr/bin/env python3
"""The paper's law (Algorithm 1) as a ROS 2 node (rclpy): drives robot N of a run through the
ROS 2 bridge (``launch --agent N=ros2``).

    python examples/ros2/paper_node.py --ros-args -p robot:=2

It reads ``/robotN/sensing/pose`` (geometry_msgs/PoseStamped: the robot's pose, with the heading
the robot believes it has) and ``/robotN/sensing/neighbours`` (geometry_msgs/PoseArray: each
neighbour's control point relative to this robot's, in ``robotN/base_link``, in the scenario's
edge order; NaN for a neighbour the sensor dropped), and answers each stamp once with a
geometry_msgs/Twist on ``/robotN/cmd_vel``: the axle mid-point's forward speed and yaw rate.

The arithmetic is ``examples/python/paper_agent.py``'s, operation for operation (the gradient
law, eq. 13; the look-ahead transform of ERRATA section 2); the bridge does the rest as our
agent does (v_L, v_R = v -+ omega l / 2, then the scaling to v_m). ROS parameters: ``robot``,
``gain``, ``velocity`` (v*, world frame), ``desired`` (d*_ij in the neighbours' order),
``lookahead`` (c, m), ``stamped`` (publish geometry_msgs/TwistStamped with the sample's stamp,
for a bridge started with ``launch --param N.cmd_vel=stamped``).
"""

import math
import sys

import rclpy
from geometry_msgs.msg import PoseArray, PoseStamped, Twist, TwistStamped
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

# The paper's triangle (scenarios/default.toml): d*_ij in each robot's neighbour order.
PAPER_DESIRED = {1: [1.0, 1.7320508075688772], 2: [1.0, 2.0], 3: [2.0, 1.7320508075688772]}


def rho(gain, beta_m2, desired_distance_m):
    """rho_ij = K (beta^2 - d^4) / beta^2, eq. (12)."""
    d2 = desired_distance_m * desired_distance_m
    return gain * (beta_m2 * beta_m2 - d2 * d2) / (beta_m2 * beta_m2)


def gradient_law(gain, velocity, neighbours):
    """v_i = v* - sum_j rho_ij (p_i - p_j), eq. (13); ``neighbours`` are (dx, dy, d), world frame.
    None outside the law's domain (beta = 0, or a non-finite reading)."""
    vx, vy = velocity
    for dx, dy, d in neighbours:
        if not (math.isfinite(dx) and math.isfinite(dy)):
            return None
        px, py = -dx, -dy
        beta = px * px + py * py
        if beta == 0.0:
            return None
        r = rho(gain, beta, d)
        vx = vx - r * px
        vy = vy - r * py
    return vx, vy


def twist_for(theta, body_neighbours, gain, velocity, desired, lookahead):
    """(v, omega) for one sample: body-frame readings to the world frame, the law, the
    look-ahead transform. A dropped neighbour (NaN) is left out, as the sensor leaves it out."""
    s, c = math.sin(theta), math.cos(theta)
    world = []
    for (bx, by), d in zip(body_neighbours, desired):
        if math.isnan(bx) and math.isnan(by):
            continue
        world.append((c * bx - s * by, s * bx + c * by, d))
    v = gradient_law(gain, velocity, world)
    if v is None:
        return 0.0, 0.0
    vx, vy = v
    return c * vx + s * vy, (-s * vx + c * vy) / lookahead


class PaperNode(Node):
    def __init__(self):
        super().__init__("paper_node")
        self.robot = self.declare_parameter("robot", 2).value
        self.gain = self.declare_parameter("gain", 0.15).value
        self.velocity = list(self.declare_parameter("velocity", [0.25, 0.4330127018922193]).value)
        self.desired = list(self.declare_parameter("desired", PAPER_DESIRED.get(self.robot, [1.0])).value)
        self.lookahead = self.declare_parameter("lookahead", 0.1655).value
        self.stamped = self.declare_parameter("stamped", False).value
        qos = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE,
                         history=HistoryPolicy.KEEP_LAST, durability=DurabilityPolicy.VOLATILE)
        ns = f"/robot{self.robot}"
        self.pub = self.create_publisher(TwistStamped if self.stamped else Twist, f"{ns}/cmd_vel", qos)
        self.poses, self.neighbours, self.answered = {}, {}, set()
        self.create_subscription(PoseStamped, f"{ns}/sensing/pose", self.on_pose, qos)
        self.create_subscription(PoseArray, f"{ns}/sensing/neighbours", self.on_neighbours, qos)

    @staticmethod
    def key(header):
        return (header.stamp.sec, header.stamp.nanosec)

    def on_pose(self, m):
        self.poses[self.key(m.header)] = m
        self.answer(self.key(m.header))

    def on_neighbours(self, m):
        self.neighbours[self.key(m.header)] = m
        self.answer(self.key(m.header))

    def answer(self, k):
        """One Twist per stamp, once both halves of the sample are there."""
        if k in self.answered or k not in self.poses or k not in self.neighbours:
            return
        pose = self.poses.pop(k)
        q = pose.pose.orientation
        theta = 2.0 * math.atan2(q.z, q.w)
        body = [(p.position.x, p.position.y) for p in self.neighbours.pop(k).poses]
        v, omega = twist_for(theta, body, self.gain, self.velocity, self.desired, self.lookahead)
        t = Twist()
        t.linear.x, t.angular.z = v, omega
        if self.stamped:
            m = TwistStamped()
            m.header.stamp, m.header.frame_id, m.twist = pose.header.stamp, f"robot{self.robot}/base_link", t
            t = m
        self.pub.publish(t)
        self.answered.add(k)
        # Bounded memory: only recent stamps are kept.
        if len(self.answered) > 1000:
            self.answered = set(sorted(self.answered)[-100:])
        for d in (self.poses, self.neighbours):
            while len(d) > 100:
                d.pop(min(d))


def main():
    rclpy.init(args=sys.argv)
    node = PaperNode()
    try:
        rclpy.spin(node)
    except (KeyboardInterrupt, rclpy.executors.ExternalShutdownException):
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


if __name__ == "__main__":
    main()
