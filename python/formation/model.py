"""An external plant model in Python: a simulator of one's own as the plant's model.

The launcher starts the program of ``[plant] model = "external"``, ``program = [...]`` (or
``launch --plant-model PROGRAM``) with ``--domain D`` appended. The program joins the run, and the
plant, which keeps the cycle, the watchdog, the sensor and every check, asks it for each tick's
step over iceoryx2 (``formation/model/request`` -> ``formation/model/reply``, the Rust
``plant::bus::IoxModelLink``)::

    from formation import run_model

    def make_step(config):           # a ModelConfig
        def step(tick, dt_s, wheels):  # wheels: [(left_mps, right_mps)] per robot
            return [(pose, applied, torque) for ...]  # at the END of the tick
        return step

    run_model(make_step)

The plant refuses a reply with a wrong tick, a wrong robot count or a number that is not finite
or out of bounds, and the run ends (exit 1) naming the program; so does a reply that does not come
within ``plant.step_timeout_s``. This side checks only the shape of what ``step`` returns.
"""

import argparse
import ctypes
import numbers
import sys
import traceback

import iceoryx2 as iox2

from . import ipc
from .agent import (
    ArgumentError,
    _domain,
    _interrupted,
    _Parser,
    program_name,
    start_process,
    terminating,
)
from .messages import EVENT_KIND_FUTEX, EVENT_KIND_SOCKET, MAX_ROBOTS, ModelReply, ModelRequest

#: The plant's requests (plant -> model) and the model's replies (``ipc::names::MODEL_*``).
MODEL_REQUEST = "formation/model/request"
MODEL_REPLY = "formation/model/reply"
#: ``MODEL_SIZES`` in ``ipc/src/channel.rs``.
MODEL_SIZES = {"publishers": 2, "subscribers": 2, "buffer": 4}
#: How long the model waits for a request before it checks that its launcher is still there.
IDLE_CHECK_S = 0.5


class ModelConfig:
    """What a model is told of the run (from the launcher's RunConfig).

    ``initial_poses`` is a list of (x_m, y_m, theta_rad); ``plant`` a dict of the run's
    ``[plant]`` dynamic parameters (mass_kg, yaw_inertia_kgm2, wheel_radius_m, velocity_gain,
    max_torque_nm, substep_s); ``run`` the whole RunConfig (a ctypes structure)."""

    __slots__ = (
        "robot_count",
        "dt_s",
        "initial_poses",
        "axle_track_m",
        "lookahead_m",
        "max_wheel_speed_mps",
        "plant",
        "run",
    )

    def __init__(self, run):
        self.robot_count = run.robot_count
        self.dt_s = 1.0 / run.rate_hz
        n = min(run.robot_count, MAX_ROBOTS)
        self.initial_poses = [(p.x_m, p.y_m, p.theta_rad) for p in run.initial_poses[:n]]
        self.axle_track_m = run.axle_track_m
        self.lookahead_m = run.lookahead_m
        self.max_wheel_speed_mps = run.max_wheel_speed_mps
        p = run.plant
        self.plant = {
            "mass_kg": p.mass_kg,
            "yaw_inertia_kgm2": p.yaw_inertia_kgm2,
            "wheel_radius_m": p.wheel_radius_m,
            "velocity_gain": p.velocity_gain,
            "max_torque_nm": p.max_torque_nm,
            "substep_s": p.substep_s,
        }
        self.run = run

    def __repr__(self) -> str:
        fields = (f"{k}={getattr(self, k)!r}" for k in self.__slots__ if k != "run")
        return f"ModelConfig({', '.join(fields)})"


# --- the command line ---------------------------------------------------------------------------


def parser(prog: str = "model") -> argparse.ArgumentParser:
    p = _Parser(prog=prog, description="An external plant model: joins the run live in DOMAIN and steps its robots.")
    p.add_argument("--domain", default=ipc.DEFAULT_DOMAIN, type=_domain, metavar="DOMAIN",
                   help="The run's domain (its iceoryx2 prefix): 1 to 32 of A-Z a-z 0-9 _ - (default formation).")
    return p


def parse_args(argv, prog: str = "model") -> str:
    """The domain of ``argv`` (without the program name); ArgumentError if bad."""
    return parser(prog).parse_args(list(argv)).domain


# --- what step returns ----------------------------------------------------------------------------


class StepError(ValueError):
    """``step`` returned something other than one (pose, applied, torque) per robot."""


def _reals(value, count: int) -> bool:
    return (isinstance(value, (tuple, list)) and len(value) == count
            and all(isinstance(x, numbers.Real) and not isinstance(x, bool) for x in value))


def _shown(value) -> str:
    s = repr(value)
    return s if len(s) <= 200 else s[:200] + "..."


def step_result(result, tick: int, robot_count: int):
    """The reply's robots as floats from what ``step`` returned: a list of ``robot_count``
    (pose, applied, torque) with pose = 3 real numbers, applied and torque 2 each; anything else
    is refused with a :class:`StepError` naming the robot and the value. NaN and infinities pass:
    the plant refuses them, and the run ends naming this program."""
    if not isinstance(result, (tuple, list)) or len(result) != robot_count:
        raise StepError(f"tick {tick}: step returned {_shown(result)}, not a list of {robot_count} "
                        "(pose, applied, torque), one per robot")
    out = []
    for i, robot in enumerate(result):
        ok = (isinstance(robot, (tuple, list)) and len(robot) == 3 and _reals(robot[0], 3) and _reals(robot[1], 2)
              and _reals(robot[2], 2))
        if not ok:
            raise StepError(f"tick {tick}: robot {i + 1}: step returned {_shown(robot)}, not ((x_m, y_m, theta_rad), "
                            "(left_mps, right_mps), (left_nm, right_nm))")
        out.append(tuple(tuple(float(x) for x in part) for part in robot))
    return out


def reply_of(tick: int, robots) -> ModelReply:
    """The ModelReply of tick ``tick`` with ``robots`` as :func:`step_result` gives them."""
    reply = ModelReply(tick=tick, robot_count=len(robots))
    for slot, (pose, applied, torque) in zip(reply.robots, robots):
        slot.pose.x_m, slot.pose.y_m, slot.pose.theta_rad = pose
        slot.applied.left_mps, slot.applied.right_mps = applied
        slot.torque_nm[0], slot.torque_nm[1] = torque
    return reply


# --- joining and serving --------------------------------------------------------------------------


class ModelError(Exception):
    """Why the model program stopped with an error."""


def join(domain: str):
    """The node and the run's RunConfig in ``domain`` (waiting up to 10 s for the run); None on
    SIGINT/SIGTERM first."""
    node = ipc.node(domain, "plant-model")
    run = ipc.read_config(node, ipc.JOIN_TIMEOUT_S, terminating)
    if run is None:
        if terminating():
            return None
        raise ModelError(f"no run is live in domain `{domain}` (waited 10s for its launcher)")
    if run.event_kind != EVENT_KIND_SOCKET:
        kind = "futex" if run.event_kind == EVENT_KIND_FUTEX else f"code {run.event_kind}"
        raise ModelError(
            f"the run in domain `{domain}` uses {kind} events, which this process cannot speak: "
            "iceoryx2's Python binding has only socket events; start the run with --events socket"
        )
    return node, run


class ModelBus:
    """The model's ports: the reply publisher first, then the request listener, then the request
    subscriber (once the launcher sees it, the model is ready for tick 0)."""

    def __init__(self, node, launcher_pid: int):
        data, event = ipc._channel(node, MODEL_REPLY, MODEL_REPLY, ModelReply, MODEL_SIZES)
        with ipc._cannot(f"create a publisher on `{MODEL_REPLY}`"):
            self.publisher = data.publisher_builder().create()
        with ipc._cannot(f"create a notifier on `{MODEL_REPLY}`"):
            self.notifier = event.notifier_builder().create()
        rdata, revent = ipc._channel(node, MODEL_REQUEST, MODEL_REQUEST, ModelRequest, MODEL_SIZES)
        with ipc._cannot(f"create a listener on `{MODEL_REQUEST}`"):
            self.listener = revent.listener_builder().create()
        with ipc._cannot(f"create a subscriber on `{MODEL_REQUEST}`"):
            self.subscriber = rdata.subscriber_builder().create()
        self._services = (data, event, rdata, revent)
        self.launcher_pid = launcher_pid
        self._timeout = iox2.Duration.from_secs_f64(IDLE_CHECK_S)

    def next(self):
        """Waits up to IDLE_CHECK_S: ("requests", [ModelRequest, ...]), ("idle",) or ("terminate",)."""
        if terminating():
            return ("terminate",)
        try:
            self.listener.timed_wait(self._timeout)
        except Exception as e:  # ListenerWaitError
            if not ipc.is_interrupt(e):
                raise ipc.IpcError(f"cannot wait on a listener: {e}") from e
            if _interrupted():
                return ("terminate",)
        got = []
        while True:
            try:
                sample = self.subscriber.receive()
            except Exception as e:
                raise ipc.IpcError(f"cannot receive on `{MODEL_REQUEST}`: {e}") from e
            if sample is None:
                break
            request = ModelRequest()
            ctypes.memmove(ctypes.addressof(request), sample.payload_ptr, ctypes.sizeof(ModelRequest))
            got.append(request)
            sample.delete()
        return ("requests", got) if got else ("idle",)

    def send(self, reply: ModelReply) -> None:
        try:
            self.publisher.loan_uninit().write_payload(reply).send()
            self.notifier.notify()
        except Exception as e:  # iceoryx2's exceptions have no common base
            raise ipc.IpcError(f"cannot send on `{MODEL_REPLY}`: {e}") from e

    def launcher_alive(self) -> bool:
        return ipc.process_alive(self.launcher_pid)

    def close(self) -> None:
        self.subscriber.delete()
        self.listener.delete()
        self.notifier.delete()
        self.publisher.delete()


def serve(step, robot_count: int, bus) -> None:
    """Answers every request with ``step``'s result until the stop request, SIGINT/SIGTERM, or the
    launcher's end. An exception of ``step`` (or a StepError) propagates."""
    while True:
        got = bus.next()
        if got[0] == "terminate":
            return
        if got[0] == "idle":
            if bus.launcher_alive():
                continue
            return
        for request in got[1]:
            if request.stop != 0:
                return
            n = min(request.robot_count, MAX_ROBOTS)
            wheels = [(w.left_mps, w.right_mps) for w in request.wheels[:n]]
            robots = step_result(step(request.tick, request.dt_s, wheels), request.tick, robot_count)
            bus.send(reply_of(request.tick, robots))


def main(make_step, argv=None, prog: str = "model") -> int:
    """Runs the model of ``make_step`` with the arguments ``argv`` (default ``sys.argv[1:]``);
    returns the exit code: 0 when the run ended, the launcher left, or SIGINT/SIGTERM; 1 on an
    error or an exception of ``make_step``/``step`` (traceback on stderr); 2 for a bad command line."""
    try:
        domain = start_process(argv, prog, parse_args, parser)
    except ArgumentError:
        return 2
    bus = None
    try:
        joined = join(domain)
        if joined is None:
            return 0
        node, run = joined
        try:
            step = make_step(ModelConfig(run))
        except Exception:
            traceback.print_exc()
            print(f"{prog}: error: make_step raised an exception (traceback above)", file=sys.stderr)
            return 1
        bus = ModelBus(node, run.launcher_pid)
        try:
            serve(step, run.robot_count, bus)
        except (ipc.IpcError, ModelError):
            raise
        except StepError as e:
            print(f"{prog}: error: {e}", file=sys.stderr)
            return 1
        except Exception:
            traceback.print_exc()
            print(f"{prog}: error: the step function raised an exception (traceback above)", file=sys.stderr)
            return 1
        return 0
    except (ipc.IpcError, ModelError) as e:
        print(f"{prog}: error: {e}", file=sys.stderr)
        return 1
    finally:
        if bus is not None:
            bus.close()


def run_model(make_step, argv=None) -> None:
    """Runs an external plant model, then exits the process: reads ``--domain D`` from
    ``sys.argv``, joins the run, calls ``make_step(config)`` once with a :class:`ModelConfig`, then
    ``step(tick, dt_s, wheels)`` once per tick and sends the plant what it returns. Exits 0 when
    the run ends, when its launcher is gone, or on SIGINT/SIGTERM; 1 on an error or an exception;
    2 for a bad command line."""
    sys.exit(main(make_step, argv, prog=program_name("model")))
