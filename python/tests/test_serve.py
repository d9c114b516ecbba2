"""The agent's loop over a stand-in bus: what it sends, when it stops."""

import math
import time

import pytest

from formation import messages
from formation.agent import Config, Fault, serve

from test_sensed import run_config, sample


class FakeBus:
    """Hands out scripted steps; records the commands."""

    def __init__(self, steps, launcher_alive=True):
        self.steps = list(steps)
        self.sent = []
        self.alive = launcher_alive
        self.alive_checks = 0

    def next(self):
        return self.steps.pop(0) if self.steps else ("terminate",)

    def send(self, command):
        self.sent.append(messages.WheelCommand.from_buffer_copy(bytes(command)))

    def launcher_alive(self):
        self.alive_checks += 1
        return self.alive


def step(tick, stop=0, received_ns=None):
    s = sample()
    s.tick = tick
    s.stop = stop
    return ("sample", s, received_ns if received_ns is not None else time.monotonic_ns())


CONFIG = Config(run_config())


def test_every_sample_is_answered_and_stamped_like_the_rust_agent():
    seen = []

    def control(s):
        seen.append((s.tick, s.robot_id))
        return (0.25, -0.5)

    before = time.monotonic_ns()
    bus = FakeBus([step(3, received_ns=before), ("idle",), step(4), ("sample", sample(), before)])
    serve(2, control, CONFIG, bus)
    assert [c.tick for c in bus.sent] == [3, 4, 41]
    assert seen == [(3, 2), (4, 2), (41, 2)]
    first = bus.sent[0]
    assert first.robot_id == 2 and first._reserved == 0
    assert (first.wheels.left_mps, first.wheels.right_mps) == (0.25, -0.5)
    assert first.sensing_sent_ns == 123456789
    assert first.sensing_received_ns == before
    assert before <= first.sent_ns <= time.monotonic_ns()


def test_the_stop_flag_ends_the_loop_without_an_answer():
    bus = FakeBus([step(1), step(2, stop=1), step(3)])
    serve(2, lambda s: (0.0, 0.0), CONFIG, bus)
    assert [c.tick for c in bus.sent] == [1]
    assert len(bus.steps) == 1


def test_idle_goes_on_while_the_launcher_lives_and_ends_when_it_is_gone():
    bus = FakeBus([("idle",), ("idle",), step(1), ("idle",)], launcher_alive=True)
    serve(2, lambda s: (0.0, 0.0), CONFIG, bus)  # ends at the scripted terminate
    assert bus.alive_checks == 3 and len(bus.sent) == 1
    gone = FakeBus([("idle",), step(1)], launcher_alive=False)
    serve(2, lambda s: (0.0, 0.0), CONFIG, gone)
    assert gone.sent == [] and len(gone.steps) == 1


def test_a_non_finite_answer_is_sent_as_it_is():
    bus = FakeBus([step(1)])
    serve(2, lambda s: (float("nan"), float("inf")), CONFIG, bus)
    w = bus.sent[0].wheels
    assert math.isnan(w.left_mps) and w.right_mps == math.inf


def test_an_exception_of_the_control_function_propagates():
    def control(s):
        raise ZeroDivisionError("boom")

    with pytest.raises(ZeroDivisionError):
        serve(2, control, CONFIG, FakeBus([step(1)]))
    with pytest.raises((TypeError, ValueError)):
        serve(2, lambda s: 0.5, CONFIG, FakeBus([step(1)]))


def test_faults_as_the_rust_agent_injects_them():
    bus = FakeBus([step(9), step(10)])
    serve(3, lambda s: (0.1, 0.2), CONFIG, bus, Fault("nan", 10, 3))
    assert bus.sent[0].wheels.left_mps == 0.1 and math.isnan(bus.sent[1].wheels.left_mps)
    bus = FakeBus([step(9), step(10)])
    serve(3, lambda s: (0.1, 0.2), CONFIG, bus, Fault("impostor", 10, 3))
    assert [c.robot_id for c in bus.sent] == [3, 1]
