"""Testing a controller without processes, for pytest: a sample and a configuration with
defaults (:func:`sensed`, :func:`config`), and a recorded run fed back tick by tick
(:func:`recorded`).

::

    from formation import testing

    def test_stands_still_on_its_slot():
        s = testing.sensed(robot_id=2, pose=(5.0, 0.0, 1.5707963267948966),
                           neighbours=[(1, -5.0, -0.1655, 1.0), (3, -2.8, 5.1345, 2.0)])
        assert control(s) == pytest.approx((0.0857, 0.7), abs=1e-4)

    def test_replays_my_run():
        for s, recorded in testing.recorded("runs/my-run", robot=2):
            if recorded is not None:
                assert control(s) == recorded, f"tick {s.tick}"

:func:`config` defaults to the paper's section-4 configuration (``scenarios/default.toml``,
as ``RunConfig::paper()`` in Rust; a test compares it with a recorded run's). A recorded run is
read through ``launch export RUN --robot ID``, which writes it as JSON lines: this package does
not read ``run.bin`` itself.
"""

import json
import math
import os
import pathlib
import shutil
import subprocess
import tempfile

from .agent import Config, Sensed
from .messages import MAX_EDGES, MAX_NEIGHBOURS, MAX_ROBOTS, RunConfig

#: The paper's section-4 robots and formation (``scenarios/default.toml``).
PAPER = {
    "rate_hz": 20.0,
    "gain": 0.15,
    "velocity_mps": (0.25, 0.4330127018922193),
    "axle_track_m": 0.331,
    "lookahead_m": 0.1655,
    "max_wheel_speed_mps": 0.7,
    "hold_ticks": 2,
    "initial_poses": [(0.0, 0.0, 0.0), (5.0, 0.0, math.pi / 2), (2.2, 5.3, math.pi)],
    "edges": [(1, 2, 1.0), (2, 3, 2.0), (1, 3, 1.7320508075688772)],
    # The kinematic plant (model 0), with the P3-DX's dynamic parameters (``math::dynamics``).
    "plant": {"model": 0, "mass_kg": 9.0, "yaw_inertia_kgm2": 0.2641395, "wheel_radius_m": 0.0975,
              "velocity_gain": 2.0, "max_torque_nm": 3.0, "substep_s": 0.005},
    # An ideal world-frame sensor.
    "sensing": {},
}


def run_config(**fields) -> RunConfig:
    """A ``formation.messages.RunConfig`` (the ctypes structure) of the paper's section 4, with
    ``fields`` changed: any key of :data:`PAPER` by its Rust name (``gain=0.3``,
    ``velocity_mps=(0, 0)``, ``initial_poses=[(x, y, theta), ...]``, ``edges=[(i, j, d), ...]``;
    ``robot_count`` and ``edge_count`` follow), and ``plant``/``sensing`` as dicts of their fields.
    An unknown key is a ``TypeError`` that names it."""
    unknown = sorted(set(fields) - set(PAPER) - {"event_kind", "launcher_pid"})
    if unknown:
        raise TypeError(f"run_config: unknown field {unknown[0]!r} (known: {', '.join(sorted(PAPER))})")
    values = dict(PAPER, **fields)
    poses, edges = list(values["initial_poses"]), list(values["edges"])
    if len(poses) > MAX_ROBOTS:
        raise ValueError(f"run_config: initial_poses has {len(poses)} robots, at most {MAX_ROBOTS}")
    if len(edges) > MAX_EDGES:
        raise ValueError(f"run_config: edges has {len(edges)} edges, at most {MAX_EDGES}")
    run = RunConfig()
    for name in ("rate_hz", "gain", "axle_track_m", "lookahead_m", "max_wheel_speed_mps", "hold_ticks"):
        setattr(run, name, values[name])
    run.velocity_mps[0], run.velocity_mps[1] = values["velocity_mps"]
    run.robot_count, run.edge_count = len(poses), len(edges)
    run.event_kind = values.get("event_kind", 0)
    run.launcher_pid = values.get("launcher_pid", 0)
    for slot, (x, y, theta) in zip(run.initial_poses, poses):
        slot.x_m, slot.y_m, slot.theta_rad = x, y, theta
    for slot, (i, j, d) in zip(run.edges, edges):
        slot.i, slot.j, slot.distance_m = i, j, d
    for part in ("plant", "sensing"):
        target = getattr(run, part)
        known = {name for name, _ in target._fields_ if name != "_reserved"}
        # A dict given replaces single fields of the paper's, not all of them.
        given = dict(PAPER[part], **(fields.get(part) or {}))
        for key, value in given.items():
            if key not in known:
                raise TypeError(f"run_config: unknown field {part}.{key!r} (known: {', '.join(sorted(known))})")
            setattr(target, key, value)
    return run


def config(params: dict = None, **fields) -> Config:
    """The ``s.config`` a controller gets: :func:`run_config` with ``fields`` changed, and the
    controller's own ``params`` (a dict, empty by default)."""
    return Config(run_config(**fields), params)


_config = config  # `sensed` has a parameter of that name


def sensed(robot_id: int = 1, tick: int = 0, time_s: float = None, pose=(0.0, 0.0, 0.0), neighbours=(),
           frame: str = "world", heading_rad: float = None, config: Config = None, sent_ns: int = 0) -> Sensed:
    """A sample ``s`` as ``control(s)`` gets it, with defaults: robot 1 at tick 0, at the origin
    heading +x, no neighbours, the world frame, :func:`config`'s configuration. ``time_s``
    defaults to ``tick * config.dt``; ``heading_rad`` to ``pose[2]``; ``neighbours`` are
    ``(id, dx, dy, desired_distance_m)`` with (dx, dy) = p_j - p_i of the control points in
    ``frame`` ("world" or "body")."""
    if frame not in ("world", "body"):
        raise ValueError(f"sensed: frame {frame!r} is not 'world' or 'body'")
    neighbours = [tuple(n) for n in neighbours]
    if len(neighbours) > MAX_NEIGHBOURS:
        raise ValueError(f"sensed: {len(neighbours)} neighbours, at most {MAX_NEIGHBOURS}")
    for n in neighbours:
        if len(n) != 4:
            raise ValueError(f"sensed: neighbour {n!r} is not (id, dx, dy, desired_distance_m)")
    config = config if config is not None else _config()
    pose = tuple(float(v) for v in pose)
    if len(pose) != 3:
        raise ValueError(f"sensed: pose {pose!r} is not (x, y, theta)")
    time_s = tick * config.dt if time_s is None else time_s
    heading_rad = pose[2] if heading_rad is None else heading_rad
    return Sensed(tick, time_s, robot_id, pose, neighbours, frame, heading_rad, sent_ns, config)


def _num(value):
    """A number of an export: NaN and infinities come as the strings "NaN", "inf", "-inf"."""
    return float(value) if isinstance(value, str) else value


def _config_of(first: dict) -> Config:
    c = first["config"]
    plant = {k: _num(v) for k, v in c["plant"].items()}
    sensing = {k: _num(v) for k, v in c["sensing"].items()}
    run = run_config(
        rate_hz=_num(c["rate_hz"]),
        gain=_num(c["gain"]),
        velocity_mps=tuple(_num(v) for v in c["velocity_mps"]),
        axle_track_m=_num(c["axle_track_m"]),
        lookahead_m=_num(c["lookahead_m"]),
        max_wheel_speed_mps=_num(c["max_wheel_speed_mps"]),
        hold_ticks=c["hold_ticks"],
        initial_poses=[tuple(_num(v) for v in p) for p in c["initial_poses"]],
        edges=[(e[0], e[1], _num(e[2])) for e in c["edges"]],
        event_kind=c["event_kind"],
        launcher_pid=c["launcher_pid"],
        plant=plant,
        sensing=sensing,
    )
    return Config(run, first.get("params") or {})


def read_export(path, robot: int = None):
    """The ticks of a ``launch export`` file: yields ``(s, recorded)`` per tick, ``s`` a
    :class:`formation.Sensed` whose ``s.config`` is the run's (with the robot's params) and
    ``recorded`` the ``(left, right)`` its agent sent, or ``None`` when none came in time.
    ``robot``, when given, must be the exported one."""
    with open(path, encoding="utf-8") as f:
        first = f.readline()
        if not first:
            raise ValueError(f"{path}: empty, not a `launch export` file")
        head = json.loads(first)
        if "config" not in head or "robot" not in head:
            raise ValueError(f"{path}: line 1 is not a `launch export` header (no config and robot)")
        robot_id = head["robot"]
        if robot is not None and robot != robot_id:
            raise ValueError(f"{path} holds robot {robot_id}'s ticks, not robot {robot}'s")
        cfg = _config_of(head)
        for number, line in enumerate(f, start=2):
            try:
                t = json.loads(line)
            except ValueError as e:
                raise ValueError(f"{path}: line {number}: {e}") from None
            recorded = t["recorded"]
            s = Sensed(
                t["tick"],
                _num(t["time_s"]),
                robot_id,
                tuple(_num(v) for v in t["pose"]),
                [(n[0], _num(n[1]), _num(n[2]), _num(n[3])) for n in t["neighbours"]],
                t["frame"],
                _num(t["heading_rad"]),
                0,
                cfg,
            )
            yield s, None if recorded is None else (_num(recorded[0]), _num(recorded[1]))


def launch_program() -> str:
    """The ``launch`` to export with: ``$FORMATION_BIN_DIR/launch``, else the repository's
    ``target/release/launch`` (beside ``python/``), else ``launch`` on ``PATH``."""
    candidates = []
    if os.environ.get("FORMATION_BIN_DIR"):
        candidates.append(pathlib.Path(os.environ["FORMATION_BIN_DIR"]) / "launch")
    candidates.append(pathlib.Path(__file__).resolve().parents[2] / "target" / "release" / "launch")
    for c in candidates:
        if c.is_file() and os.access(c, os.X_OK):
            return str(c)
    found = shutil.which("launch")
    if found:
        return found
    raise FileNotFoundError(
        "no `launch` to export the run with: build it (`cargo build --release`), or set FORMATION_BIN_DIR "
        f"(looked at {', '.join(str(c) for c in candidates)} and PATH)"
    )


def export(run, robot: int, out, launch: str = None) -> pathlib.Path:
    """Runs ``launch export RUN --robot ROBOT --out OUT``; raises ``RuntimeError`` with its
    message when it fails (no such run, no such robot)."""
    launch = launch or launch_program()
    done = subprocess.run([launch, "export", str(run), "--robot", str(robot), "--out", str(out)],
                          capture_output=True, text=True)
    if done.returncode != 0:
        raise RuntimeError(f"`launch export {run} --robot {robot}` exited {done.returncode}: {done.stderr.strip()}")
    return pathlib.Path(out)


def recorded(run, robot: int, launch: str = None):
    """Robot ``robot``'s ticks of the recorded run ``run``: yields ``(s, recorded)`` as
    :func:`read_export`. ``run`` is a run folder or its ``run.bin`` (read through ``launch
    export``, into a temporary file), or a file ``launch export`` wrote (read as it is: the one
    to keep beside a test, since it stays readable when ``run.bin``'s format changes)."""
    path = pathlib.Path(run)
    if path.is_file():
        with open(path, "rb") as f:
            if f.read(1) == b"{":
                yield from read_export(path, robot)
                return
    with tempfile.TemporaryDirectory(prefix="formation-export-") as tmp:
        path = export(run, robot, pathlib.Path(tmp) / f"robot{robot}.jsonl", launch)
        yield from read_export(path, robot)
