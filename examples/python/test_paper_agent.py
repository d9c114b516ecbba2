"""Tests of ``paper_agent.py`` as a controller's author writes them, with ``formation.testing``:
one on a sample built with defaults, one that records a run with this agent driving robot 2 and
replays it through ``control`` in this process, bit for bit.

    target/py-venv/bin/python -m pytest examples/python

The second needs a built ``launch`` (``cargo build --release``; or ``FORMATION_BIN_DIR``);
``cargo test`` runs this file (``tests/tests/suite/examples.rs``).
"""

import os
import pathlib
import subprocess
import sys
import uuid

import pytest

from formation import testing

import paper_agent

HERE = pathlib.Path(__file__).resolve().parent

#: The paper's section 4 with a noisy, late, dropping body-frame sensor, 2 s.
NOISY = """
name = "paper-agent-noisy"
duration_s = 2.0
[sensing]
noise_std_m = 0.02
delay_ticks = 2
dropout = 0.1
frame = "body"
heading_noise_std_rad = 0.01
seed = 7
[[robots]]
pose = [0.0, 0.0, 0.0]
[[robots]]
pose = [5.0, 0.0, 1.5707963267948966]
params = { note = "from the scenario" }
[[robots]]
pose = [2.2, 5.3, 3.141592653589793]
[[edges]]
between = [1, 2]
distance = 1.0
[[edges]]
between = [2, 3]
distance = 2.0
[[edges]]
between = [3, 1]
distance = 1.7320508075688772
"""


def test_robot_2_at_the_start_of_the_paper_s_run():
    s = testing.sensed(robot_id=2, pose=(5.0, 0.0, 1.5707963267948966),
                       neighbours=[(1, -5.0, -0.1655, 1.0), (3, -2.8, 5.1345, 2.0)])
    # The Rust law's values (python/tests/test_paper_law.py).
    assert paper_agent.control(s) == (0.08571529366859276, 0.7)


def test_standing_on_its_slot_it_moves_with_the_formation():
    # Every distance as desired: only v* is left, which the robot heading along it drives at once.
    c = testing.config()
    s = testing.sensed(pose=(0.0, 0.0, 1.0471975511965976), neighbours=[(2, 1.0, 0.0, 1.0)], config=c)
    left, right = paper_agent.control(s)
    assert left == pytest.approx(0.5, abs=1e-12) and right == pytest.approx(0.5, abs=1e-12)


def test_a_recorded_run_replays_bit_for_bit(tmp_path):
    launch = testing.launch_program()
    scenario = tmp_path / "noisy.toml"
    scenario.write_text(NOISY)
    run = tmp_path / "run"
    # The test harness gives it its own domain (tests/tests/suite/examples.rs); else a random one.
    domain = os.environ.get("FORMATION_EXAMPLE_DOMAIN") or f"pyex-{uuid.uuid4().hex[:10]}"
    done = subprocess.run(
        [launch, "--scenario", str(scenario), "--mode", "lockstep", "--quiet", "--no-plots", "--no-mcap",
         "--out", str(run), "--domain", domain, "--agent", f"2={sys.executable} {HERE / 'paper_agent.py'}"],
        capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stdout + done.stderr
    compared = 0
    for s, recorded in testing.recorded(run, robot=2, launch=launch):
        assert s.config.params == {"note": "from the scenario"}
        if recorded is not None:
            assert paper_agent.control(s) == recorded, f"tick {s.tick}"
            compared += 1
    assert compared == 41
    # The run's configuration is testing.config()'s but for the sensor: the defaults are the paper's.
    first, _ = next(testing.recorded(run, robot=2, launch=launch))
    mine, theirs = testing.config().run, first.config.run
    for name in ("rate_hz", "gain", "axle_track_m", "lookahead_m", "max_wheel_speed_mps", "hold_ticks",
                 "robot_count", "edge_count", "event_kind"):
        assert getattr(mine, name) == getattr(theirs, name), name
    assert list(mine.velocity_mps) == list(theirs.velocity_mps)
    for i in range(3):
        assert (mine.initial_poses[i].x_m, mine.initial_poses[i].y_m, mine.initial_poses[i].theta_rad) == (
            theirs.initial_poses[i].x_m, theirs.initial_poses[i].y_m, theirs.initial_poses[i].theta_rad)
        assert (mine.edges[i].i, mine.edges[i].j, mine.edges[i].distance_m) == (
            theirs.edges[i].i, theirs.edges[i].j, theirs.edges[i].distance_m)
    for name, _ in mine.plant._fields_:
        if name != "_reserved":
            assert getattr(mine.plant, name) == getattr(theirs.plant, name), f"plant.{name}"
