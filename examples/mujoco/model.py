"""MuJoCo as the plant's model program: the paper's robots (robots.py) answer every step of the run.

    ./target/release/launch --mode lockstep --scenario scenarios/dynamic.toml \\
        --plant-model "target/py-venv/bin/python examples/mujoco/model.py"

The launcher appends the arguments ``formation.run_model`` reads; the run's ``[plant]`` dynamic
parameters (mass, yaw inertia, wheel radius, loop gain, torque limit, sub-step) and the robots'
axle track and initial poses come with the run's configuration, so the MuJoCo robots are the
built-in dynamic plant's. README.md says how they are modelled.
"""

import pathlib
import sys

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent))

from formation import run_model  # noqa: E402

import robots  # noqa: E402


def plant_params(config):
    """The run's dynamic parameters, the P3-DX's where the run gives none."""
    given = dict(getattr(config, "plant", None) or {})
    return {key: float(given.get(key, default)) for key, default in robots.P3DX.items()}


def make_step(config):
    fleet = robots.Fleet([tuple(q) for q in config.initial_poses], plant_params(config), config.axle_track_m)
    if fleet.n != config.robot_count:
        raise ValueError(f"robot_count {config.robot_count} but {fleet.n} initial poses")

    def step(tick, dt_s, wheels):
        if len(wheels) != fleet.n:
            raise ValueError(f"step {tick}: {len(wheels)} wheel commands for {fleet.n} robots")
        return fleet.step(dt_s, wheels)

    return step


if __name__ == "__main__":
    run_model(make_step)
