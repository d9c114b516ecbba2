"""The Sensing sample -> `s` conversion, and the RunConfig -> `s.config` one."""

import math

from formation import messages
from formation.agent import Config, sensed


def run_config():
    r = messages.RunConfig()
    r.rate_hz = 20.0
    r.gain = 0.15
    r.velocity_mps[0] = 0.25
    r.velocity_mps[1] = 0.4330127018922193
    r.axle_track_m = 0.331
    r.lookahead_m = 0.1655
    r.max_wheel_speed_mps = 0.7
    r.robot_count = 3
    r.launcher_pid = 1234
    return r


def sample(frame=messages.FRAME_WORLD, count=2):
    s = messages.Sensing()
    s.tick = 41
    s.time_s = 2.05
    s.robot_id = 2
    s.pose = messages.Pose(5.0, -1.0, 1.25)
    for k, (j, dx, dy, d) in enumerate([(1, -5.0, 0.5, 1.0), (3, -2.5, 4.0, 2.0), (9, 7.0, 7.0, 7.0)]):
        n = s.neighbours[k]
        n.id, n.displacement_m[0], n.displacement_m[1], n.desired_distance_m = j, dx, dy, d
    s.neighbour_count = count
    s.heading_rad = 1.3
    s.sent_ns = 123456789
    s.frame = frame
    return s


def test_config_has_the_controller_parameters():
    c = Config(run_config())
    assert (c.gain, c.velocity, c.axle_track, c.lookahead, c.max_wheel_speed) == (
        0.15,
        (0.25, 0.4330127018922193),
        0.331,
        0.1655,
        0.7,
    )
    assert c.rate_hz == 20.0 and c.dt == 1.0 / 20.0 and c.robot_count == 3
    assert c.run.launcher_pid == 1234
    assert "gain=0.15" in repr(c)


def test_a_sample_becomes_s_with_only_its_valid_neighbours():
    c = Config(run_config())
    s = sensed(sample(), c)
    assert s.tick == 41 and s.time_s == 2.05 and s.robot_id == 2
    assert s.pose == (5.0, -1.0, 1.25)
    assert s.neighbours == [(1, -5.0, 0.5, 1.0), (3, -2.5, 4.0, 2.0)]
    assert s.frame == "world" and s.heading_rad == 1.3
    assert s.sent_ns == 123456789
    assert s.config is c
    assert isinstance(s.tick, int) and isinstance(s.neighbours[0][0], int)
    assert "neighbours=" in repr(s)


def test_body_frame_readings_are_handed_over_as_sent():
    s = sensed(sample(frame=messages.FRAME_BODY), Config(run_config()))
    assert s.frame == "body"
    assert s.neighbours[0] == (1, -5.0, 0.5, 1.0)  # not rotated: the controller does it
    assert s.heading_rad == 1.3 and s.pose[2] == 1.25


def test_no_neighbours_and_a_count_beyond_the_array():
    c = Config(run_config())
    assert sensed(sample(count=0), c).neighbours == []
    # A corrupt count reads no further than the array (as Sensing::neighbours()).
    assert len(sensed(sample(count=1000), c).neighbours) == messages.MAX_NEIGHBOURS


def test_non_finite_readings_are_handed_over_as_they_are():
    raw = sample()
    raw.neighbours[0].displacement_m[0] = float("nan")
    s = sensed(raw, Config(run_config()))
    assert math.isnan(s.neighbours[0][1])
