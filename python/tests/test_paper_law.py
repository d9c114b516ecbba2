"""examples/python/paper_agent.py against the Rust law, bit for bit.

The expected values were printed by a throwaway Rust program that ran `shared/src/control.rs`
and `shared/src/kinematics.rs` verbatim (commit 26602ed) with the agent's frame handling
(`agents::Controller::command`, `sensor::rotate`): `{:?}` of f64 is the shortest text that reads
back to the same bits, as Python's repr, so `==` below is bit-level agreement."""

import math

import pytest

from conftest import PAPER, Cfg
from formation.agent import Sensed

WIDE = Cfg(0.6, (-0.1, 0.05), 0.4, 0.2, 100.0)
S3 = 1.7320508075688772
NAN = float("nan")

# name, body frame, pose, heading_rad, neighbours, config, Rust's (v_left, v_right)
CASES = [
    ("start_robot2", False, (5.0, 0.0, 1.5707963267948966), 1.5707963267948966,
     [(1, -5.0, -0.1655, 1.0), (3, -2.8, 5.1345, 2.0)], PAPER, (0.08571529366859276, 0.7)),
    ("two_neighbours", False, (0.0, 0.0, 0.3), 0.3,
     [(2, 2.0, 0.0, 1.0), (3, 0.0, 0.5, S3)], PAPER, (0.4167230522568097, -0.7)),
    ("at_rest_shape", False, (1.0, 2.0, -2.0), -2.0,
     [(2, 0.6, 0.8, 1.0), (3, -1.0, 1.4142135623730951, S3)], PAPER, (-0.5449015353794591, -0.4506465541209743)),
    ("unsaturated", False, (0.0, 0.0, 1.0), 1.0,
     [(2, 0.5, 0.9, 1.0)], PAPER, (0.49172568426543706, 0.5410684916943519)),
    ("body_frame", True, (3.0, -1.0, 1.2), 1.234,
     [(1, 0.7, -0.4, 1.0), (3, -1.5, 1.1, 2.0)], PAPER, (0.4898615547459325, 0.3571234936834745)),
    ("body_heading_pi", True, (0.0, 0.0, 3.141592653589793), 3.141592653589793,
     [(1, 1.0, 0.0, 1.0), (2, 0.0, -2.0, 2.0), (4, -0.3, 0.2, 0.5), (5, 3.0, 3.0, 1.5), (6, -2.0, 0.1, 1.0)],
     WIDE, (-0.22217482272273847, 2.68653857262251)),
    ("wide_no_limit", False, (-4.0, 4.0, -0.75), -0.75,
     [(2, 1.3, -0.2, 0.8), (3, -0.4, -2.2, 1.9)], WIDE, (0.9917519505898911, 0.6135037144276705)),
    ("no_neighbours", False, (0.0, 0.0, 0.1), 0.1, [], PAPER, (-0.11391090903846207, 0.6978712666402245)),
    ("coincident", False, (0.0, 0.0, 0.0), 0.0, [(2, 1.0, 0.0, 1.0), (3, 0.0, 0.0, 1.0)], PAPER, (0.0, 0.0)),
    ("nan_reading", False, (0.0, 0.0, 0.0), 0.0, [(2, NAN, 0.0, 1.0)], PAPER, (0.0, 0.0)),
    ("nan_heading", True, (0.0, 0.0, 0.0), NAN, [(2, 1.0, 0.0, 1.0)], PAPER, (0.0, 0.0)),
]


def s_of(body, pose, heading, neighbours, config, tick=5):
    return Sensed(tick, tick * config.dt, 2, pose, neighbours, "body" if body else "world", heading, 0, config)


@pytest.mark.parametrize("case", CASES, ids=[c[0] for c in CASES])
def test_bit_for_bit_the_rust_law(paper_agent, case, capsys):
    _, body, pose, heading, neighbours, config, expected = case
    got = paper_agent.control(s_of(body, pose, heading, neighbours, config))
    assert got == expected
    assert all(type(v) is float for v in got)


def test_outside_the_domain_the_robot_stops_and_says_why(paper_agent, capsys):
    assert paper_agent.control(s_of(False, (0, 0, 0), 0.0, [(3, 0.0, 0.0, 1.0)], PAPER, tick=17)) == (0.0, 0.0)
    assert capsys.readouterr().err == (
        "agent 2: tick 17: the control point of neighbour 3 coincides with this robot's (beta_ij = 0); "
        "stopping the robot\n"
    )
    paper_agent.control(s_of(False, (0, 0, 0), 0.0, [(4, math.inf, 0.0, 1.0)], PAPER))
    assert "the sensed displacement of neighbour 4 is not finite" in capsys.readouterr().err


def test_rho_by_hand(paper_agent):
    K = 0.15
    assert paper_agent.rho(K, 1.0, 1.0) == 0.0
    assert abs(paper_agent.rho(K, 4.0, 1.0) - K * 15.0 / 16.0) < 1e-15
    assert abs(paper_agent.rho(K, 0.25, 1.0) + 15.0 * K) < 1e-12


def test_at_the_desired_distance_the_law_is_the_desired_velocity(paper_agent):
    v = paper_agent.gradient_law(0.15, (0.25, 0.4330127018922193), [(2, 0.6, 0.8, 1.0)])
    assert math.hypot(v[0] - 0.25, v[1] - 0.4330127018922193) < 1e-15


def test_transform_and_scaling_by_hand(paper_agent):
    # Heading +x, velocity +y: turn on the spot, v_L = -v_y, v_R = +v_y (c = l/2).
    left, right = paper_agent.wheel_speeds_for_velocity(0.0, 0.0, 0.3, 0.331, 0.1655)
    assert abs(left + 0.3) < 1e-15 and abs(right - 0.3) < 1e-15
    # ERRATA 3: the ratio is kept, the larger wheel at the limit; inside the limit untouched.
    assert paper_agent.scale_to_limit(1.4, -0.35, 0.7) == (0.7, -0.175)
    assert paper_agent.scale_to_limit(0.5, -0.69, 0.7) == (0.5, -0.69)
