"""Tests of the MuJoCo robots (robots.py) against the built-in dynamic plant: by hand, on the
closed forms of math/src/dynamics.rs, and on a recorded 20 s run of the paper's formation on
the built-in dynamic plant (3 N·m), whose applied wheel commands are replayed tick by tick.

    target/py-venv/bin/python -m pytest examples/mujoco

The recorded run needs a built ``launch`` (``cargo build --release``; or ``FORMATION_BIN_DIR``);
``cargo test`` runs this file (``tests/tests/suite/mujoco.rs``).
"""

import csv
import math
import os
import pathlib
import subprocess
import uuid

import mujoco
import numpy as np
import pytest

from formation import testing

import robots

HERE = pathlib.Path(__file__).resolve().parent
ROOT = HERE.parents[1]
P = robots.P3DX
L = robots.AXLE_TRACK_M
#: The goal: every robot within 5 mm of the built-in plant over the 20 s run.
AGREEMENT_M = 0.005


def rolling_inertia(fleet, i, qdot_of):
    """2 × the kinetic energy of robot i (as MuJoCo's mass matrix has it) at the joint speeds
    qdot_of(names) gives: the effective mass or inertia of a unit rolling motion."""
    m = fleet.model
    full = np.zeros((m.nv, m.nv))
    mujoco.mj_fullM(m, fleet.data, full)
    qdot = np.zeros(m.nv)
    for name, speed in qdot_of.items():
        qdot[m.jnt_dofadr[m.joint(f"r{i}_{name}").id]] = speed
    return float(qdot @ full @ qdot)


def test_rolling_robots_have_the_plant_s_mass_and_yaw_inertia():
    # The plant's m and I are the whole robot's, wheels included: at 1 m/s forwards (wheels at
    # 1/r rad/s) the kinetic energy is m/2, turning at 1 rad/s (wheels at ∓l/(2r)) it is I/2.
    fleet = robots.Fleet([(0.0, 0.0, 0.0), (1.0, 2.0, 3.0)])
    r = P["wheel_radius_m"]
    for i in (1, 2):
        assert rolling_inertia(fleet, i, {"x": 1.0, "left": 1 / r, "right": 1 / r}) == pytest.approx(9.0, rel=1e-12)
        turn = {"yaw": 1.0, "left": -0.5 * L / r, "right": 0.5 * L / r}
        assert rolling_inertia(fleet, i, turn) == pytest.approx(P["yaw_inertia_kgm2"], rel=1e-12)
        # The wheels' own mass and spin inertia are part of it, not added to it.
        assert fleet.model.body_subtreemass[fleet.model.body(f"r{i}").id] < 9.0
    assert fleet.pose(1) == pytest.approx((1.0, 2.0, 3.0), abs=1e-15)
    assert fleet.rims(1) == (0.0, 0.0)


@pytest.mark.parametrize("mass_kg, yaw_inertia_kgm2, wheel_radius_m, axle_track_m", [
    (0.5, 1e-3, 0.05, 0.3),   # light and slim: the wheels are made lighter than 0.1 kg
    (500.0, 80.0, 0.2, 1.0),  # a heavy robot
])
def test_other_robots_of_the_scenario_s_keys_have_their_mass_and_yaw_inertia(
        mass_kg, yaw_inertia_kgm2, wheel_radius_m, axle_track_m):
    params = dict(P, mass_kg=mass_kg, yaw_inertia_kgm2=yaw_inertia_kgm2, wheel_radius_m=wheel_radius_m)
    fleet = robots.Fleet([(0.0, 0.0, 0.0)], params, axle_track_m)
    r, l = wheel_radius_m, axle_track_m
    assert rolling_inertia(fleet, 1, {"x": 1.0, "left": 1 / r, "right": 1 / r}) == pytest.approx(mass_kg, rel=1e-12)
    turn = {"yaw": 1.0, "left": -0.5 * l / r, "right": 0.5 * l / r}
    assert rolling_inertia(fleet, 1, turn) == pytest.approx(yaw_inertia_kgm2, rel=1e-12)
    chassis = fleet.model.body("r1").id
    assert fleet.model.body_mass[chassis] >= 0.9 * mass_kg * (1 - 1e-12)  # the wheels at most a tenth
    assert fleet.model.body_inertia[chassis][2] >= 0.9 * yaw_inertia_kgm2 * (1 - 1e-12)


def test_a_full_step_accelerates_at_the_torque_limit():
    # As math/src/dynamics.rs's unit test: 0 → 0.7 m/s wants 14.4 N·m and gets 3, so the whole first
    # tick is at the limit, a = 2 τ_max / (m r) = 6.838 m/s² (wheel inertia included in m).
    fleet = robots.Fleet([(0.0, 0.0, 0.0)])
    [(pose, rims, torque)] = fleet.step(0.05, [(0.7, 0.7)])
    a = 2.0 * 3.0 / (9.0 * 0.0975)
    assert torque == (3.0, 3.0)
    assert rims[0] == pytest.approx(a * 0.05, rel=1e-4) and rims[1] == pytest.approx(a * 0.05, rel=1e-4)
    # MuJoCo's semi-implicit Euler puts x ahead of ½ a t² by a h t / 2 (h its 0.5 ms step): 1 % of
    # it after 50 ms; the lead is h/2 times the speed gained, and goes when the speed does.
    assert pose[0] == pytest.approx(0.5 * a * 0.05**2 + 0.5 * a * robots.TIMESTEP_S * 0.05, rel=1e-3)
    assert abs(pose[1]) < 1e-9 and abs(pose[2]) < 1e-9
    # 40 ticks on it settles at the command, straight.
    for _ in range(39):
        [(pose, rims, torque)] = fleet.step(0.05, [(0.7, 0.7)])
    assert rims == pytest.approx((0.7, 0.7), abs=1e-6)
    assert abs(pose[1]) < 1e-9 and abs(pose[2]) < 1e-9


def test_turning_on_the_spot_keeps_the_axle_mid_point_and_has_the_yaw_inertia():
    # Opposite wheels at the limit: I ω̇ = 2 τ_max l / (2 r), the body's centre stays.
    fleet = robots.Fleet([(-1.0, 0.5, 0.3)])
    [(pose, rims, torque)] = fleet.step(0.05, [(-0.7, 0.7)])
    assert torque == (-3.0, 3.0)
    yaw_accel = 3.0 * L / (0.0975 * P["yaw_inertia_kgm2"])
    assert (rims[1] - rims[0]) / L == pytest.approx(yaw_accel * 0.05, rel=1e-4)
    assert pose[2] - 0.3 == pytest.approx(0.5 * yaw_accel * 0.05 * (0.05 + robots.TIMESTEP_S), rel=1e-3)
    for _ in range(39):
        [(pose, rims, _)] = fleet.step(0.05, [(-0.7, 0.7)])
    assert math.hypot(pose[0] + 1.0, pose[1] - 0.5) < 1e-9
    assert rims == pytest.approx((-0.7, 0.7), abs=1e-6)


def recorded_run(tmp_path):
    """Runs scenarios/dynamic.toml (the paper's formation on the built-in dynamic plant, 3 N·m,
    20 s) in lockstep; returns poses.csv's rows per tick, each a list per robot."""
    launch = testing.launch_program()
    run = tmp_path / "builtin"
    # The test harness gives it its own domain (tests/tests/suite/mujoco.rs); else a random one.
    domain = os.environ.get("FORMATION_EXAMPLE_DOMAIN") or f"mjex-{uuid.uuid4().hex[:10]}"
    done = subprocess.run(
        [launch, "--scenario", str(ROOT / "scenarios" / "dynamic.toml"), "--mode", "lockstep", "--quiet",
         "--no-plots", "--no-mcap", "--out", str(run), "--domain", domain],
        capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stdout + done.stderr
    ticks = {}
    with open(run / "poses.csv", newline="") as f:
        for row in csv.DictReader(f):
            ticks.setdefault(int(row["tick"]), []).append(row)
    return [ticks[k] for k in sorted(ticks)]


def test_the_paper_s_run_agrees_with_the_built_in_dynamic_plant(tmp_path):
    ticks = recorded_run(tmp_path)
    assert len(ticks) == 401 and all(len(t) == 3 for t in ticks)
    start = [(float(r["x"]), float(r["y"]), float(r["theta"])) for r in ticks[0]]
    fleet = robots.Fleet(start)
    worst, worst_rim, travelled = 0.0, 0.0, 0.0
    for k in range(len(ticks) - 1):
        wheels = [(float(r["v_left"]), float(r["v_right"])) for r in ticks[k]]
        out = fleet.step(0.05, wheels)
        for (pose, rims, _), want, was in zip(out, ticks[k + 1], ticks[k]):
            x, y, theta = float(want["x"]), float(want["y"]), float(want["theta"])
            worst = max(worst, math.hypot(pose[0] - x, pose[1] - y))
            assert abs(robots.wrap_angle(pose[2] - theta)) < 0.01, f"tick {k + 1}: heading {pose[2]} vs {theta}"
            worst_rim = max(worst_rim, abs(rims[0] - float(want["wheel_left"])),
                            abs(rims[1] - float(want["wheel_right"])))
            travelled += math.hypot(x - float(was["x"]), y - float(was["y"]))
    print(f"MuJoCo vs the built-in dynamic plant over 20 s: max pose difference {worst * 1000:.3f} mm, "
          f"max rim speed difference {worst_rim * 1000:.3f} mm/s, {travelled:.1f} m travelled")
    assert travelled > 20.0, "the robots moved (three robots, 20 s of the paper's run)"
    assert worst < AGREEMENT_M, f"max pose difference {worst * 1000:.3f} mm"
    assert worst_rim < 0.005, f"max rim speed difference {worst_rim * 1000:.3f} mm/s"
