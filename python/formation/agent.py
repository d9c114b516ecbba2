"""An agent in Python: joins a run, answers every sensing sample of its robot with the wheel
command a user's ``control(s)`` returns, and leaves when the run ends. It behaves like the Rust
``agent`` binary (``agents/src/lib.rs``, ``agents/src/bus.rs``): the same node name, services,
events, lock, time stamps and exits.
"""

import argparse
import json
import os
import signal
import sys
import time
import traceback
from ctypes import addressof as ctypes_addressof
from ctypes import memmove as ctypes_memmove
from ctypes import sizeof as ctypes_sizeof

import iceoryx2 as iox2

from . import ipc
from .messages import (
    EVENT_KIND_FUTEX,
    EVENT_KIND_SOCKET,
    FRAME_BODY,
    MAX_NEIGHBOURS,
    MAX_ROBOTS,
    RunConfig,
    Sensing,
    WheelCommand,
    WheelSpeeds,
)

#: How long the agent waits for a sample before it checks that its launcher is still there.
IDLE_CHECK_S = 0.5

monotonic_ns = time.monotonic_ns  # CLOCK_MONOTONIC, the clock of every `*_ns` stamp


class Config:
    """The run's parameters a controller needs, from the launcher's RunConfig.

    ``velocity`` is (vx, vy) in m/s, world frame; ``dt`` is ``1 / rate_hz``; ``run`` is the whole
    RunConfig (a ctypes structure, ``formation.messages.RunConfig``)."""

    __slots__ = (
        "gain",
        "velocity",
        "axle_track",
        "lookahead",
        "max_wheel_speed",
        "rate_hz",
        "dt",
        "robot_count",
        "run",
        "params",
    )

    def __init__(self, run: RunConfig, params: dict = None):
        self.gain = run.gain
        self.velocity = (run.velocity_mps[0], run.velocity_mps[1])
        self.axle_track = run.axle_track_m
        self.lookahead = run.lookahead_m
        self.max_wheel_speed = run.max_wheel_speed_mps
        self.rate_hz = run.rate_hz
        self.dt = 1.0 / run.rate_hz
        self.robot_count = run.robot_count
        self.run = run
        # The controller's own parameters (`[[robots]] params`, `launch --param ID.KEY=VALUE`),
        # from `--params JSON`: a dict, empty when none were given.
        self.params = dict(params or {})

    def __repr__(self) -> str:
        fields = (f"{k}={getattr(self, k)!r}" for k in self.__slots__ if k != "run")
        return f"Config({', '.join(fields)})"


class Sensed:
    """One sensing sample as ``control(s)`` gets it.

    ``pose`` is (x, y, theta) of the axle mid-point, world frame; ``neighbours`` is a list of
    (id, dx, dy, desired_distance_m): p_j - p_i of the control points in the frame ``frame``
    says ("world", or "body": robot i's own, as sent), to be rotated with ``heading_rad`` (the
    heading the robot believes it has; ``pose[2]`` in the world frame)."""

    __slots__ = ("tick", "time_s", "robot_id", "pose", "neighbours", "frame", "heading_rad", "sent_ns", "config")

    def __init__(self, tick, time_s, robot_id, pose, neighbours, frame, heading_rad, sent_ns, config):
        self.tick = tick
        self.time_s = time_s
        self.robot_id = robot_id
        self.pose = pose
        self.neighbours = neighbours
        self.frame = frame
        self.heading_rad = heading_rad
        self.sent_ns = sent_ns
        self.config = config

    def __repr__(self) -> str:
        fields = (f"{k}={getattr(self, k)!r}" for k in self.__slots__ if k != "config")
        return f"Sensed({', '.join(fields)})"


def sensed(sample: Sensing, config: Config) -> Sensed:
    """The ``s`` of a Sensing sample: only its valid neighbours, the frame by name."""
    count = min(sample.neighbour_count, MAX_NEIGHBOURS)
    neighbours = [
        (n.id, n.displacement_m[0], n.displacement_m[1], n.desired_distance_m) for n in sample.neighbours[:count]
    ]
    p = sample.pose
    return Sensed(
        sample.tick,
        sample.time_s,
        sample.robot_id,
        (p.x_m, p.y_m, p.theta_rad),
        neighbours,
        "body" if sample.frame == FRAME_BODY else "world",
        sample.heading_rad,
        sample.sent_ns,
        config,
    )


# --- the command line ---------------------------------------------------------------------------

U64_MAX = 2**64 - 1


class ArgumentError(Exception):
    """A bad command line; the text says which argument and why."""


def _whole(what: str, limit: int, least: int = 0):
    def parse(text: str) -> int:
        # As Rust parses an unsigned integer: ASCII digits, an optional leading '+'.
        digits = text[1:] if text.startswith("+") else text
        if not digits or not digits.isascii() or not digits.isdigit() or not least <= int(digits) <= limit:
            raise argparse.ArgumentTypeError(f"invalid value '{text}': {what} is a whole number from {least} to {limit}")
        return int(digits)

    return parse


def _domain(text: str) -> str:
    try:
        return ipc.check_domain(text)
    except ipc.InvalidDomain as e:
        raise argparse.ArgumentTypeError(str(e)) from None


class _Parser(argparse.ArgumentParser):
    def error(self, message):  # argparse would print and exit; we raise, main says it
        raise ArgumentError(message)


class Args:
    """The agent's command line: ``--id N [--domain D] [--fault nan|impostor [--fault-from K]]``."""

    def __init__(self, robot_id: int, domain: str = ipc.DEFAULT_DOMAIN, fault: str = None, fault_from: int = 0,
                 params: dict = None):
        self.id = robot_id
        self.domain = domain
        self.fault = fault
        self.fault_from = fault_from
        self.params = dict(params or {})

    def __repr__(self) -> str:
        return (f"Args(id={self.id}, domain={self.domain!r}, fault={self.fault!r}, fault_from={self.fault_from}, "
                f"params={self.params!r})")


#: The longest ``--params`` an agent reads, bytes (as the Rust agent).
MAX_PARAMS_BYTES = 64 << 10


def _params(text: str) -> dict:
    if len(text.encode()) > MAX_PARAMS_BYTES:
        raise argparse.ArgumentTypeError(f"{len(text.encode())} bytes, at most {MAX_PARAMS_BYTES}")
    try:
        value = json.loads(text)
    except ValueError as e:
        raise argparse.ArgumentTypeError(f"invalid value '{text}': not JSON ({e})") from None
    if not isinstance(value, dict):
        raise argparse.ArgumentTypeError(f"invalid value '{text}': not a JSON object")
    return value


def parser(prog: str = "agent") -> argparse.ArgumentParser:
    p = _Parser(prog=prog, description="Robot N's controller: joins the run live in DOMAIN and drives robot N.")
    p.add_argument("--id", required=True, type=_whole("a robot id", MAX_ROBOTS, least=1), metavar="ID",
                   help="Robot id (1-based, as in the scenario's [[robots]] order; at most 16).")
    p.add_argument("--domain", default=ipc.DEFAULT_DOMAIN, type=_domain, metavar="DOMAIN",
                   help="The run's domain (its iceoryx2 prefix): 1 to 32 of A-Z a-z 0-9 _ - (default formation).")
    p.add_argument("--fault", choices=["nan", "impostor"],
                   help="Fault injection: from tick --fault-from on, send NaN wheel speeds (nan) or stamp "
                        "the commands with the next robot's id (impostor).")
    p.add_argument("--fault-from", type=_whole("a tick", U64_MAX), default=None,
                   metavar="FAULT_FROM", help="The first tick of --fault (default 0).")
    p.add_argument("--params", type=_params, default=None, metavar="JSON",
                   help="The controller's parameters, a JSON object (s.config.params); the launcher passes "
                        "the scenario's [[robots]] params and --param ID.KEY=VALUE so.")
    return p


def parse_args(argv, prog: str = "agent") -> Args:
    """The agent's arguments from ``argv`` (without the program name); ArgumentError if bad."""
    ns = parser(prog).parse_args(list(argv))
    if ns.fault_from is not None and ns.fault is None:
        raise ArgumentError("argument --fault-from: requires --fault")
    return Args(ns.id, ns.domain, ns.fault, ns.fault_from or 0, ns.params)


# --- joining and serving --------------------------------------------------------------------------


class AgentError(Exception):
    """Why an agent stopped with an error (the texts are the Rust ``AgentError``'s)."""


_terminate = []  # non-empty once SIGINT or SIGTERM arrived


def _on_termination(signum, frame):
    _terminate.append(signum)


def terminating() -> bool:
    """Whether SIGINT or SIGTERM asked this process to shut down."""
    return bool(_terminate)


def catch_termination() -> None:
    """SIGINT and SIGTERM set a flag that the loop reads (instead of KeyboardInterrupt or the
    default action): the wait they interrupt returns, and the agent leaves cleanly."""
    signal.signal(signal.SIGINT, _on_termination)
    signal.signal(signal.SIGTERM, _on_termination)


class Joined:
    """An agent that has joined its run: its node, the run's configuration, its robot's lock."""

    def __init__(self, robot_id, domain, node, run, lock):
        self.robot_id = robot_id
        self.domain = domain
        self.node = node
        self.run = run
        self.lock = lock


def join(robot_id: int, domain: str) -> Joined:
    """Joins the run in ``domain`` as agent ``robot_id`` (``agents::join``): reads the run's
    configuration (waiting up to 10 s), checks the id, and takes the robot's lock."""
    node = ipc.node(domain, f"agent-{robot_id}")
    run = ipc.read_config(node, ipc.JOIN_TIMEOUT_S, terminating)
    if run is None:
        if terminating():
            return None
        raise AgentError(f"no run is live in domain `{domain}` (waited 10s for its launcher)")
    if run.event_kind != EVENT_KIND_SOCKET:
        kind = "futex" if run.event_kind == EVENT_KIND_FUTEX else f"code {run.event_kind}"
        raise AgentError(
            f"the run in domain `{domain}` uses {kind} events, which this process cannot speak: "
            "iceoryx2's Python binding has only socket events; start the run with --events socket"
        )
    if not 1 <= robot_id <= run.robot_count:
        raise AgentError(f"`--id {robot_id}`: the run in domain `{domain}` has robots 1 to {run.robot_count}")
    held = ipc.lock_agent(domain, robot_id)
    if isinstance(held, ipc.LockHolder):
        raise AgentError(
            f"agent {robot_id} is already running in domain `{domain}` ({held}); "
            "two controllers must never drive one robot"
        )
    return Joined(robot_id, domain, node, run, held)


class Bus:
    """The agent's ports (``IoxAgentBus``): the command publisher first (once the plant sees our
    subscriber it expects our commands), then the sensing listener and subscriber."""

    def __init__(self, node, robot_id: int, launcher_pid: int):
        self.commands = ipc.Sender(node, robot_id)
        self.sensing = ipc.Receiver(node, robot_id)
        self.launcher_pid = launcher_pid
        self._timeout = iox2.Duration.from_secs_f64(IDLE_CHECK_S)
        self._latest = Sensing()
        self._size = ctypes_sizeof(Sensing)

    def next(self):
        """Waits up to IDLE_CHECK_S for samples: ("sample", Sensing, received_ns) with the
        newest, ("idle",) or ("terminate",)."""
        if terminating():
            return ("terminate",)
        try:
            self.sensing.listener.timed_wait(self._timeout)
        except Exception as e:  # ListenerWaitError
            if not ipc.is_interrupt(e):
                raise ipc.IpcError(f"cannot wait on a listener: {e}") from e
            # A signal: SIGINT/SIGTERM end the agent, any other (SIGCONT) means look again.
            if _interrupted():
                return ("terminate",)
        received = None
        subscriber = self.sensing.subscriber
        latest = self._latest
        while True:
            try:
                sample = subscriber.receive()
            except Exception as e:
                raise ipc.IpcError(f"cannot receive on `{self.sensing.name}`: {e}") from e
            if sample is None:
                break
            ctypes_memmove(ctypes_addressof(latest), sample.payload_ptr, self._size)
            received = monotonic_ns()
            sample.delete()
        if received is None:
            return ("idle",)
        return ("sample", latest, received)

    def send(self, command: WheelCommand) -> None:
        self.commands.send(command)

    def launcher_alive(self) -> bool:
        return ipc.process_alive(self.launcher_pid)

    def close(self) -> None:
        self.sensing.close()
        self.commands.close()


def _interrupted() -> bool:
    # A Python function: entering it runs the pending signal handlers first.
    return terminating()


class Fault:
    """``--fault``: from tick ``from_tick`` on, NaN wheel speeds or the next robot's id."""

    def __init__(self, kind: str, from_tick: int, robots: int):
        self.kind = kind
        self.from_tick = from_tick
        self.robots = robots

    def apply(self, command: WheelCommand) -> WheelCommand:
        if command.tick >= self.from_tick:
            if self.kind == "nan":
                command.wheels = WheelSpeeds(float("nan"), float("nan"))
            else:
                command.robot_id = command.robot_id % max(self.robots, 1) + 1
        return command


class CommandError(ValueError):
    """``control`` returned something other than two real numbers."""


def wheel_speeds(value, tick: int):
    """``(left, right)`` as floats from what ``control`` returned: exactly two real numbers (int or
    float; a bool, a string, a 3-tuple are refused with a :class:`CommandError` naming the
    value). NaN and infinities pass: the plant refuses them, as the Rust agent's."""
    import numbers

    def real(x):
        return isinstance(x, numbers.Real) and not isinstance(x, bool)

    if isinstance(value, (tuple, list)) and len(value) == 2 and all(real(x) for x in value):
        return float(value[0]), float(value[1])
    shown = repr(value)
    if len(shown) > 200:
        shown = shown[:200] + "..."
    raise CommandError(f"tick {tick}: control returned {shown}, not two real numbers (v_left, v_right) in m/s")


def serve(robot_id: int, control, config: Config, bus, fault: Fault = None) -> None:
    """The agent's loop: answer every newest sample with a command; return at the stop, at
    SIGINT/SIGTERM, or when the launcher is gone. An exception of ``control`` propagates."""
    while True:
        step = bus.next()
        kind = step[0]
        if kind == "terminate":
            return
        if kind == "idle":
            if bus.launcher_alive():
                continue
            return
        _, sample, received_ns = step
        if sample.stop != 0:
            return
        left, right = wheel_speeds(control(sensed(sample, config)), sample.tick)
        command = WheelCommand(
            tick=sample.tick,
            robot_id=robot_id,
            _reserved=0,
            wheels=WheelSpeeds(float(left), float(right)),
            sensing_sent_ns=sample.sent_ns,
            sensing_received_ns=received_ns,
            sent_ns=0,
        )
        if fault is not None:
            command = fault.apply(command)
        command.sent_ns = monotonic_ns()
        bus.send(command)


def start_process(argv, prog: str, parse, make_parser):
    """What a process the launcher starts does first (an agent, a plant model): its output line
    by line, its command line ``argv`` (default ``sys.argv[1:]``) parsed by ``parse(argv, prog)``,
    iceoryx2's log quiet, SIGINT/SIGTERM caught. A bad command line is said on stderr with the
    usage of ``make_parser(prog)``, and its :class:`ArgumentError` raised again (exit 2)."""
    argv = sys.argv[1:] if argv is None else argv
    # The launcher reads our output through a pipe: a line each, as it is written, not a block
    # at the end (so that the run's logs and /log have it at its tick).
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.reconfigure(line_buffering=True)
        except (AttributeError, ValueError):
            pass
    try:
        parsed = parse(argv, prog)
    except ArgumentError as e:
        print(f"error: {e}\n\n{make_parser(prog).format_usage().rstrip()}\n\nFor more information, try '--help'.",
              file=sys.stderr)
        raise
    iox2.set_log_level(iox2.LogLevel.Error)
    catch_termination()
    return parsed


def program_name(default: str) -> str:
    """The name the process was started as (``sys.argv[0]``'s file name), else ``default``."""
    return os.path.basename(sys.argv[0]) if sys.argv and sys.argv[0] else default


def main(control, argv=None, prog: str = "agent") -> int:
    """Runs agent ``--id N`` of ``argv`` (default ``sys.argv[1:]``) with ``control``; returns the
    exit code: 0 when the run ended, the launcher left, or SIGINT/SIGTERM; 1 on an error or an
    exception of ``control`` (its traceback on stderr); 2 for a bad command line."""
    try:
        args = start_process(argv, prog, parse_args, parser)
    except ArgumentError:
        return 2
    bus = None
    try:
        joined = join(args.id, args.domain)
        if joined is None:
            return 0
        config = Config(joined.run, args.params)
        bus = Bus(joined.node, args.id, joined.run.launcher_pid)
        fault = Fault(args.fault, args.fault_from, joined.run.robot_count) if args.fault else None
        try:
            serve(args.id, control, config, bus, fault)
        except (ipc.IpcError, AgentError):
            raise
        except CommandError as e:
            print(f"agent {args.id}: error: {e}", file=sys.stderr)
            return 1
        except Exception:
            traceback.print_exc()
            print(f"agent {args.id}: error: the control function raised an exception (traceback above)",
                  file=sys.stderr)
            return 1
        return 0
    except (ipc.IpcError, AgentError) as e:
        print(f"agent {args.id}: error: {e}", file=sys.stderr)
        return 1
    finally:
        if bus is not None:
            bus.close()


def run_agent(control, argv=None) -> None:
    """Runs an agent whose wheel commands ``control(s)`` returns, then exits the process.

    Reads ``--id N [--domain D]`` from ``sys.argv``, joins the run live in domain D, calls
    ``control`` once per sensing sample of robot N with a :class:`Sensed` ``s`` and sends the
    ``(v_left, v_right)`` it returns (m/s) to the plant. Exits 0 when the run ends, when its
    launcher is gone, or on SIGINT/SIGTERM (as the Rust agent); 1 on an error or if ``control``
    raised (traceback on stderr); 2 for a bad command line."""
    sys.exit(main(control, argv, prog=program_name("agent")))
