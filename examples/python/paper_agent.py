#!/usr/bin/env python3
"""The paper's controller (Algorithm 1) as a Python agent.

    python examples/python/paper_agent.py --id 2 --domain formation

The same arithmetic as the Rust agent, operation for operation, so that a run with this agent is
the all-Rust run to the last bit (``math/src/control.rs``, ``math/src/kinematics.rs``,
``math/src/sensor.rs``, ``agents/src/paper.rs``; the corrected formulas of ``ERRATA.md``):

1. A body-frame reading is rotated into the world frame with the heading the robot believes it
   has (``s.heading_rad``), which then also steers the transform (``sensor::to_world``).
2. The gradient law, eq. (13): v = v* - sum_j rho_ij (p_i - p_j), with
   rho_ij = K (beta^2 - d^4) / beta^2 and beta = |p_i - p_j|^2, eq. (12). The displacements are
   those of the control points p = (x + c cos(theta), y + c sin(theta)), which the plant measures.
3. The look-ahead transform to wheel speeds (ERRATA section 2): v = cos(theta) vx + sin(theta) vy,
   omega = (-sin(theta) vx + cos(theta) vy) / c, v_L = v - omega l / 2, v_R = v + omega l / 2.
4. The curvature-preserving scaling (ERRATA section 3): both wheels times
   min{1, v_m / max(|v_L|, |v_R|)}; a command within the limit is left untouched.

Outside the law's domain (a non-finite reading, or a neighbour's control point on top of this
robot's: beta = 0) the robot stops (0, 0), with a line on stderr as the Rust agent prints.
"""

import math
import sys


class ControlError(Exception):
    """The law has no value for this reading (``math::control::ControlError``)."""


def _max(a: float, b: float) -> float:
    """Rust's ``f64::max``: the larger, ignoring a NaN."""
    if a != a:
        return b
    if b != b:
        return a
    return a if a >= b else b


def rho(gain: float, beta_m2: float, desired_distance_m: float) -> float:
    """rho_ij = K (beta^2 - d^4) / beta^2, eq. (12)."""
    d2 = desired_distance_m * desired_distance_m
    return gain * (beta_m2 * beta_m2 - d2 * d2) / (beta_m2 * beta_m2)


def to_world(frame: str, heading_rad: float, dx: float, dy: float):
    """A reported displacement in the world frame: a body-frame one rotated by R(heading)."""
    if frame != "body":
        return dx, dy
    s, c = math.sin(heading_rad), math.cos(heading_rad)
    return c * dx - s * dy, s * dx + c * dy


def gradient_law(gain: float, velocity, neighbours):
    """v_i = v* - sum_j rho_ij (p_i - p_j), eq. (13); ``neighbours`` are (id, dx, dy, d) with
    (dx, dy) = p_j - p_i in the world frame."""
    vx, vy = velocity
    for j, dx, dy, d in neighbours:
        if not (math.isfinite(dx) and math.isfinite(dy)):
            raise ControlError(f"the sensed displacement of neighbour {j} is not finite")
        px, py = -dx, -dy  # p_i - p_j
        beta = px * px + py * py
        if beta == 0.0:
            raise ControlError(f"the control point of neighbour {j} coincides with this robot's (beta_ij = 0)")
        r = rho(gain, beta, d)
        vx = vx - r * px
        vy = vy - r * py
    return vx, vy


def wheel_speeds_for_velocity(theta_rad: float, vx: float, vy: float, axle_track_m: float, lookahead_m: float):
    """The wheel speeds that move the control point with (vx, vy) at heading theta (ERRATA 2)."""
    s, c = math.sin(theta_rad), math.cos(theta_rad)
    forward = c * vx + s * vy
    omega = (-s * vx + c * vy) / lookahead_m
    half = 0.5 * omega * axle_track_m
    return forward - half, forward + half


def scale_to_limit(left: float, right: float, max_wheel_speed_mps: float):
    """Both wheels scaled by min{1, v_m / max(|v_L|, |v_R|)} (ERRATA 3)."""
    largest = _max(abs(left), abs(right))
    if largest <= max_wheel_speed_mps:
        return left, right
    s = max_wheel_speed_mps / largest
    return s * left, s * right


def algorithm1(s):
    """Algorithm 1 for one sensing sample ``s`` (a ``formation.Sensed``): (v_left, v_right), m/s.
    Raises ControlError outside the law's domain."""
    c = s.config
    theta = s.heading_rad if s.frame == "body" else s.pose[2]
    world = [(j,) + to_world(s.frame, theta, dx, dy) + (d,) for j, dx, dy, d in s.neighbours]
    vx, vy = gradient_law(c.gain, c.velocity, world)
    left, right = wheel_speeds_for_velocity(theta, vx, vy, c.axle_track, c.lookahead)
    return scale_to_limit(left, right, c.max_wheel_speed)


def control(s):
    """The agent's answer to ``s``: Algorithm 1, or a stop outside the law's domain."""
    try:
        return algorithm1(s)
    except ControlError as e:
        print(f"agent {s.robot_id}: tick {s.tick}: {e}; stopping the robot", file=sys.stderr)
        return 0.0, 0.0


if __name__ == "__main__":
    import formation

    formation.run_agent(control)
