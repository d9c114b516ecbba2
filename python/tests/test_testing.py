"""formation.testing: the sample and configuration builders and the reader of `launch export`
files, without a run (the example's test, examples/python/test_paper_agent.py, replays a real
recorded run through it)."""

import json
import math

import pytest

from formation import testing
from formation.agent import Config, Sensed


def test_config_defaults_to_the_paper_s_section_4():
    c = testing.config()
    assert isinstance(c, Config)
    assert (c.gain, c.velocity, c.axle_track, c.lookahead, c.max_wheel_speed) == (
        0.15, (0.25, 0.4330127018922193), 0.331, 0.1655, 0.7)
    assert (c.rate_hz, c.dt, c.robot_count, c.params) == (20.0, 0.05, 3, {})
    run = c.run
    assert (run.edge_count, run.edges[2].i, run.edges[2].j, run.edges[2].distance_m) == (3, 1, 3, math.sqrt(3))
    assert (run.initial_poses[1].x_m, run.initial_poses[1].theta_rad) == (5.0, math.pi / 2)


def test_config_changes_only_what_is_given():
    c = testing.config(params={"damping": 0.3}, gain=0.3, velocity_mps=(0.0, 0.0),
                       initial_poses=[(0, 0, 0), (3, 0, 0)], edges=[(1, 2, 1.5)], sensing={"frame": 1})
    assert (c.gain, c.velocity, c.robot_count, c.params) == (0.3, (0.0, 0.0), 2, {"damping": 0.3})
    assert (c.run.edge_count, c.run.edges[0].distance_m, c.run.sensing.frame) == (1, 1.5, 1)
    assert c.axle_track == 0.331


def test_an_unknown_field_is_named():
    with pytest.raises(TypeError, match="unknown field 'gian'"):
        testing.config(gian=0.3)
    with pytest.raises(TypeError, match=r"unknown field plant\.'mass'"):
        testing.config(plant={"mass": 3})


def test_sensed_has_defaults_and_takes_keywords():
    s = testing.sensed()
    assert isinstance(s, Sensed)
    assert (s.tick, s.time_s, s.robot_id, s.pose, s.neighbours, s.frame, s.heading_rad) == (
        0, 0.0, 1, (0.0, 0.0, 0.0), [], "world", 0.0)
    s = testing.sensed(robot_id=2, tick=10, pose=(5.0, 0.0, 1.5), neighbours=[(1, -5.0, -0.1655, 1.0)])
    assert (s.time_s, s.heading_rad, s.neighbours, s.config.gain) == (0.5, 1.5, [(1, -5.0, -0.1655, 1.0)], 0.15)
    b = testing.sensed(frame="body", heading_rad=0.1, config=testing.config(rate_hz=10.0), tick=3)
    assert (b.frame, b.heading_rad, b.time_s) == ("body", 0.1, 0.30000000000000004)


def test_sensed_refuses_what_no_sensor_sends():
    with pytest.raises(ValueError, match="frame 'robot'"):
        testing.sensed(frame="robot")
    with pytest.raises(ValueError, match=r"neighbour \(1, 2.0\) is not"):
        testing.sensed(neighbours=[(1, 2.0)])
    with pytest.raises(ValueError, match="16 neighbours, at most 15"):
        testing.sensed(neighbours=[(i, 1.0, 0.0, 1.0) for i in range(16)])


def test_the_paper_agent_on_a_built_sample(paper_agent):
    # Robot 2 at the start of the paper's run (python/tests/test_paper_law.py: Rust's values).
    s = testing.sensed(robot_id=2, tick=5, pose=(5.0, 0.0, 1.5707963267948966),
                       neighbours=[(1, -5.0, -0.1655, 1.0), (3, -2.8, 5.1345, 2.0)])
    assert paper_agent.control(s) == (0.08571529366859276, 0.7)


def export_file(tmp_path, ticks):
    head = {"robot": 2, "scenario": "t", "mode": "lockstep", "params": {"k": 1},
            "config": {"rate_hz": 20.0, "gain": 0.15, "velocity_mps": [0.25, 0.5], "axle_track_m": 0.331,
                       "lookahead_m": 0.1655, "max_wheel_speed_mps": 0.7, "hold_ticks": 2, "robot_count": 2,
                       "edge_count": 1, "launcher_pid": 0, "event_kind": 0,
                       "initial_poses": [[0.0, 0.0, 0.0], [1.0, 0.0, 0.0]], "edges": [[1, 2, 1.0]],
                       "plant": {"model": 0, "mass_kg": 9.0, "yaw_inertia_kgm2": 0.26, "wheel_radius_m": 0.0975,
                                 "velocity_gain": 2.0, "max_torque_nm": 3.0, "substep_s": 0.005},
                       "sensing": {"noise_std_m": 0.0, "dropout": 0.0, "heading_noise_std_rad": 0.0, "seed": 0,
                                   "delay_ticks": 0, "frame": 0}}}
    path = tmp_path / "robot2.jsonl"
    path.write_text("\n".join(json.dumps(x) for x in [head] + ticks) + "\n")
    return path


def test_an_export_reads_back_as_samples_and_recorded_commands(tmp_path):
    ticks = [
        {"tick": 0, "time_s": 0.0, "pose": [1.0, 0.0, 0.0], "heading_rad": 0.0, "frame": "world",
         "neighbours": [[1, -1.0, 0.0, 1.0]], "recorded": [0.1, 0.2]},
        {"tick": 1, "time_s": 0.05, "pose": [1.0, 0.0, 0.0], "heading_rad": 0.0, "frame": "world",
         "neighbours": [], "recorded": None},
        {"tick": 2, "time_s": 0.1, "pose": [1.0, 0.0, 0.0], "heading_rad": 0.0, "frame": "world",
         "neighbours": [], "recorded": ["NaN", "-inf"]},
    ]
    got = list(testing.read_export(export_file(tmp_path, ticks)))
    assert len(got) == 3
    s, recorded = got[0]
    assert (s.tick, s.robot_id, s.pose, s.neighbours, recorded) == (0, 2, (1.0, 0.0, 0.0), [(1, -1.0, 0.0, 1.0)],
                                                                    (0.1, 0.2))
    assert (s.config.gain, s.config.velocity, s.config.robot_count, s.config.params) == (0.15, (0.25, 0.5), 2, {"k": 1})
    assert got[1][1] is None
    left, right = got[2][1]
    assert math.isnan(left) and right == -math.inf


def test_recorded_reads_an_export_file_as_it_is(tmp_path):
    ticks = [{"tick": 0, "time_s": 0.0, "pose": [1.0, 0.0, 0.0], "heading_rad": 0.0, "frame": "body",
              "neighbours": [], "recorded": [0.09154904574840331, 0.7]}]
    path = export_file(tmp_path, ticks)
    # No `launch` is run for an export: "false" would fail.
    (s, recorded), = list(testing.recorded(path, 2, launch="false"))
    assert (s.frame, recorded) == ("body", (0.09154904574840331, 0.7))
    with pytest.raises(ValueError, match="holds robot 2's ticks, not robot 3's"):
        list(testing.recorded(path, 3))


def test_a_file_that_is_no_export_is_named(tmp_path):
    path = tmp_path / "x.jsonl"
    path.write_text('{"tick": 0}\n')
    with pytest.raises(ValueError, match="not a `launch export` header"):
        list(testing.read_export(path))


def test_no_launch_is_said(tmp_path, monkeypatch):
    with pytest.raises(RuntimeError, match="exited"):
        list(testing.recorded(tmp_path / "no-run", 2, launch="false"))
