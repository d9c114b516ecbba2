#!/usr/bin/env python3
"""The kinematic plant as an external plant model: a reference for `[plant] model = "external"`.

    launch --mode lockstep --plant-model 'python3 examples/python/kinematic_model.py'

Each robot follows the exact arc of eq. (25) under the wheel speeds the plant applies over the
tick, operation for operation as ``math::kinematics::integrate_arc`` (``math/src/kinematics.rs``)
does, so that a lockstep run with this model gives the built-in kinematic plant's poses (to the
last bit on the same libm; a test asks 1e-9 m). The applied rim speeds are the commanded ones,
the torques zero.

``--fault exit@K`` / ``hang@K`` / ``nan@K`` / ``tick@K`` make it exit (code 3), stop answering,
answer NaN or answer the wrong tick from tick K on: the fault tests of the external model use them.
"""

import math
import os
import sys
import time

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "..", "python"))

import formation  # noqa: E402


def sinc(x: float) -> float:
    """sin(x)/x, continuous at 0 (the Rust ``sinc``)."""
    if abs(x) < 1e-4:
        return 1.0 - x * x / 6.0
    return math.sin(x) / x


def wrap_angle(theta: float) -> float:
    """Into (-pi, pi] (the Rust ``wrap_angle``: ``rem_euclid`` then the shift)."""
    two_pi = math.tau
    a = theta % two_pi
    if a > math.pi:
        a -= two_pi
    return a


def integrate_arc(pose, left: float, right: float, axle_track: float, dt: float):
    """The exact arc of eq. (25) over ``dt`` with the wheel speeds held."""
    x, y, theta = pose
    v = 0.5 * (left + right)
    omega = (right - left) / axle_track
    phi = omega * dt
    chord = v * dt * sinc(0.5 * phi)
    mid = theta + 0.5 * phi
    return (x + chord * math.cos(mid), y + chord * math.sin(mid), wrap_angle(theta + phi))


def fault_of(argv):
    """``--fault KIND@TICK`` taken out of ``argv``: (kind, tick) or None, and the rest."""
    if "--fault" not in argv:
        return None, argv
    i = argv.index("--fault")
    kind, tick = argv[i + 1].split("@")
    return (kind, int(tick)), argv[:i] + argv[i + 2:]


def make_step_with(fault):
    def make_step(config):
        poses = list(config.initial_poses)
        l = config.axle_track_m

        def step(tick, dt_s, wheels):
            if fault is not None and tick >= fault[1]:
                kind = fault[0]
                if kind == "exit":
                    os._exit(3)
                if kind == "hang":
                    while True:
                        time.sleep(1)
                if kind == "nan":
                    return [((math.nan, 0.0, 0.0), w, (0.0, 0.0)) for w in wheels]
            return step_of(tick, dt_s, wheels)

        def step_of(tick, dt_s, wheels):
            out = []
            for i, (left, right) in enumerate(wheels):
                poses[i] = integrate_arc(poses[i], left, right, l, dt_s)
                out.append((poses[i], (left, right), (0.0, 0.0)))
            return out

        return step

    return make_step


if __name__ == "__main__":
    fault, rest = fault_of(sys.argv[1:])
    if fault is not None and fault[0] == "tick":
        # The wrong tick is in the reply, which the package makes: stamp it with the next tick.
        real, first = formation.model.reply_of, fault[1]
        formation.model.reply_of = lambda tick, robots: real(tick + 1 if tick >= first else tick, robots)
    formation.run_model(make_step_with(fault), rest)
