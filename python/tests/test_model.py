"""formation.run_model: its command line, the shape checks of what ``step`` returns, the reply it
makes, the configuration it hands ``make_step``, and its loop on a fake bus (no process)."""

import math

import pytest

from formation import ModelConfig, messages, model
from formation.agent import ArgumentError


def test_the_command_line_is_the_domain():
    assert model.parse_args(["--domain", "m-1_x"]) == "m-1_x"
    assert model.parse_args([]) == "formation"
    for argv in (["--domain", "no/slash"], ["--id", "1"], ["--domain"]):
        with pytest.raises(ArgumentError):
            model.parse_args(argv)
    assert model.main(lambda c: None, ["--bogus"]) == 2


def test_step_results_are_checked_for_shape_and_made_floats():
    good = [((1, 2.0, 0.5), (0.1, 0.2), (0, 0)), ((0.0, 0.0, 0.0), (0.0, 0.0), (1.5, -1.5))]
    out = model.step_result(good, 7, 2)
    assert out[0] == ((1.0, 2.0, 0.5), (0.1, 0.2), (0.0, 0.0)) and all(isinstance(x, float) for x in out[0][0])
    # NaN passes here: the plant refuses it, naming the program.
    assert math.isnan(model.step_result([((math.nan, 0, 0), (0, 0), (0, 0))], 0, 1)[0][0][0])
    for bad, says in [
        (good[:1], "not a list of 2"),
        (None, "not a list of 2"),
        ([good[0], ((0, 0), (0, 0), (0, 0))], "robot 2"),
        ([good[0], ((0, 0, 0), (0, True), (0, 0))], "robot 2"),
        ([good[0], ((0, 0, 0), (0, 0), "xy")], "robot 2"),
    ]:
        with pytest.raises(model.StepError) as e:
            model.step_result(bad, 7, 2)
        assert "tick 7" in str(e.value) and says in str(e.value)


def test_the_reply_carries_the_tick_the_count_and_the_robots():
    r = model.reply_of(12, [((1.0, 2.0, 3.0), (0.5, 0.6), (0.7, 0.8))])
    assert (r.tick, r.robot_count) == (12, 1)
    p = r.robots[0]
    assert (p.pose.x_m, p.pose.y_m, p.pose.theta_rad, p.applied.right_mps, p.torque_nm[1]) == (1.0, 2.0, 3.0, 0.6, 0.8)


def test_the_model_config_comes_from_the_run_config():
    run = messages.RunConfig(rate_hz=20.0, robot_count=2, axle_track_m=0.331, lookahead_m=0.1655)
    run.initial_poses[1].x_m = 5.0
    run.plant.mass_kg = 9.0
    c = ModelConfig(run)
    assert (c.robot_count, c.dt_s, c.initial_poses, c.axle_track_m) == (2, 0.05, [(0, 0, 0), (5.0, 0, 0)], 0.331)
    assert c.plant["mass_kg"] == 9.0 and set(c.plant) == {
        "mass_kg", "yaw_inertia_kgm2", "wheel_radius_m", "velocity_gain", "max_torque_nm", "substep_s"}


class FakeBus:
    def __init__(self, script, alive=True):
        self.script = list(script)
        self.sent = []
        self.alive = alive

    def next(self):
        return self.script.pop(0) if self.script else ("terminate",)

    def send(self, reply):
        self.sent.append(reply)

    def launcher_alive(self):
        return self.alive


def request(tick, wheels, stop=0):
    r = messages.ModelRequest(tick=tick, dt_s=0.05, robot_count=len(wheels), stop=stop)
    for slot, (left, right) in zip(r.wheels, wheels):
        slot.left_mps, slot.right_mps = left, right
    return r


def test_serve_answers_each_request_until_the_stop():
    seen = []

    def step(tick, dt_s, wheels):
        seen.append((tick, dt_s, wheels))
        return [((float(tick), 0.0, 0.0), w, (0.0, 0.0)) for w in wheels]

    bus = FakeBus([
        ("requests", [request(0, [(0.1, 0.2), (0.3, 0.4)])]),
        ("idle",),
        ("requests", [request(1, [(0, 0)] * 2), request(2, [], stop=1)]),
    ])
    model.serve(step, 2, bus)
    assert seen == [(0, 0.05, [(0.1, 0.2), (0.3, 0.4)]), (1, 0.05, [(0.0, 0.0)] * 2)]
    assert [(r.tick, r.robot_count, r.robots[0].pose.x_m) for r in bus.sent] == [(0, 2, 0.0), (1, 2, 1.0)]
    # The launcher gone: the model leaves when idle.
    gone = FakeBus([("idle",), ("requests", [request(5, [(0, 0)] * 2)])], alive=False)
    model.serve(step, 2, gone)
    assert gone.sent == [] and seen[-1][0] == 1
    # What step returns is checked before anything is sent.
    with pytest.raises(model.StepError):
        model.serve(lambda t, d, w: [], 2, FakeBus([("requests", [request(0, [(0, 0)] * 2)])]))
