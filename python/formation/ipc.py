"""The iceoryx2 side of an agent, as the ``ipc`` crate (``ipc/src/``) does it: the domain's prefix, the
service names and their settings, the run's configuration blackboard and the agent lock.

Every service is opened with exactly the settings the Rust processes use, so that whoever opens
it first creates it the same way and the others' requirements are met.
"""

import ctypes
import errno
import fcntl
import os
import re
import socket
import time

import iceoryx2 as iox2

from .messages import MAX_ROBOTS, RunConfig, Sensing, WheelCommand

#: The domain runs use unless told otherwise (``ipc::DEFAULT_DOMAIN``).
DEFAULT_DOMAIN = "formation"
#: Blackboard with the run's RunConfig under key 0.
CONFIG_SERVICE = "formation/config"
CONFIG_KEY = 0
#: The event service every agent's commands notify (the plant waits on it).
COMMAND_EVENT = "formation/command"
#: How long an agent waits for a run to appear in its domain (``ipc::JOIN_TIMEOUT``).
JOIN_TIMEOUT_S = 10.0

# Sizes of the channels (`SENSING_SIZES`, `COMMAND_SIZES` and `EVENT_PORTS` in ipc.rs).
SENSING_SIZES = {"publishers": 2, "subscribers": 4, "buffer": 4}
COMMAND_SIZES = {"publishers": 4, "subscribers": 4, "buffer": 8}
EVENT_PORTS = 4 * MAX_ROBOTS
BOARD_PORTS = 4 * MAX_ROBOTS


def command_service(robot_id: int) -> str:
    """Robot ``robot_id``'s command service (agent -> plant)."""
    return f"formation/command/{robot_id}"


def sensing_service(robot_id: int) -> str:
    """Robot ``robot_id``'s sensing service (plant -> agent); also the name of its event."""
    return f"formation/sensing/{robot_id}"


class IpcError(Exception):
    """An iceoryx2 call or a file of the domain failed; the text says which and why."""


_DOMAIN_RULE = re.compile(r"[A-Za-z0-9_-]{1,32}")


class InvalidDomain(ValueError):
    """A domain name that breaks the rule (the text is the Rust ``InvalidDomain``'s)."""

    def __init__(self, domain: str):
        super().__init__(f"domain `{domain}` is not valid: use 1 to 32 of the characters A-Z a-z 0-9 _ -")
        self.domain = domain


def check_domain(name: str) -> str:
    """``name`` if it is a valid domain (1 to 32 of ``A-Z a-z 0-9 _ -``), else InvalidDomain."""
    if not _DOMAIN_RULE.fullmatch(name):
        raise InvalidDomain(name)
    return name


def prefix(domain: str) -> str:
    """The iceoryx2 file prefix of ``domain``: ``iox2_<domain>.``."""
    return f"iox2_{domain}."


def _cannot(what: str):
    """Wraps an iceoryx2 exception as IpcError("cannot <what>: <cause>")."""

    class _Wrap:
        def __enter__(self):
            return self

        def __exit__(self, kind, value, tb):
            if value is None or isinstance(value, IpcError) or not isinstance(value, Exception):
                return False
            raise IpcError(f"cannot {what}: {value}") from value

    return _Wrap()


def config(domain: str):
    """iceoryx2's default configuration with the domain's prefix (``ipc::config``)."""
    with _cannot("use the domain as iceoryx2 prefix"):
        cfg = iox2.config.default()
        cfg.global_cfg.prefix = iox2.FileName.new(prefix(domain))
    return cfg


def node(domain: str, name: str):
    """A node of this process in ``domain`` named ``name`` (``agent-2``). iceoryx2 installs no
    signal handler: this package handles SIGINT and SIGTERM itself."""
    cfg = config(domain)
    with _cannot(f"create node `{name}` in domain `{domain}`"):
        return (
            iox2.NodeBuilder.new()
            .name(iox2.NodeName.new(name))
            .config(cfg)
            .signal_handling_mode(iox2.SignalHandlingMode.Disabled)
            .create(iox2.ServiceType.Ipc)
        )


def _channel(node_, name: str, event_name: str, payload, sizes: dict):
    """The publish-subscribe service ``name`` and the event service ``event_name``, opened or
    created with the system's settings (``Channel::open_with_event``)."""
    with _cannot(f"open service `{name}`"):
        data = (
            node_.service_builder(iox2.ServiceName.new(name))
            .publish_subscribe(payload)
            .max_publishers(sizes["publishers"])
            .max_subscribers(sizes["subscribers"])
            .subscriber_max_buffer_size(sizes["buffer"])
            .history_size(0)
            .enable_safe_overflow(True)
            .open_or_create()
        )
    with _cannot(f"open event service `{event_name}`"):
        event = (
            node_.service_builder(iox2.ServiceName.new(event_name))
            .event()
            .max_notifiers(EVENT_PORTS)
            .max_listeners(EVENT_PORTS)
            .open_or_create()
        )
    return data, event


class Sender:
    """Robot i's command publisher and the notifier of the command event."""

    def __init__(self, node_, robot_id: int):
        self.name = command_service(robot_id)
        data, event = _channel(node_, self.name, COMMAND_EVENT, WheelCommand, COMMAND_SIZES)
        with _cannot(f"create a publisher on `{self.name}`"):
            self.publisher = data.publisher_builder().create()
        with _cannot(f"create a notifier on `{self.name}`"):
            self.notifier = event.notifier_builder().create()
        self._services = (data, event)

    def send(self, command: WheelCommand) -> None:
        """Writes ``command`` into a loaned shared-memory sample, sends it and notifies."""
        try:
            self.publisher.loan_uninit().write_payload(command).send()
            self.notifier.notify()
        except Exception as e:  # iceoryx2's exceptions have no common base
            raise IpcError(f"cannot send on `{self.name}`: {e}") from e

    def close(self) -> None:
        self.notifier.delete()
        self.publisher.delete()


class Receiver:
    """Robot i's sensing subscriber and the listener of its event; the listener first, so that
    whoever sees the subscriber may rely on the notification of its first sample being heard."""

    def __init__(self, node_, robot_id: int):
        self.name = sensing_service(robot_id)
        data, event = _channel(node_, self.name, self.name, Sensing, SENSING_SIZES)
        with _cannot(f"create a listener on `{self.name}`"):
            self.listener = event.listener_builder().create()
        with _cannot(f"create a subscriber on `{self.name}`"):
            self.subscriber = data.subscriber_builder().create()
        self._services = (data, event)

    def close(self) -> None:
        self.subscriber.delete()
        self.listener.delete()


def read_config(node_, timeout_s: float = JOIN_TIMEOUT_S, stop=lambda: False):
    """The run's RunConfig from the launcher's blackboard, waiting up to ``timeout_s`` for it to
    appear (``ipc::read_config``); None when no run appeared in time or ``stop()`` said so."""
    start = time.monotonic()
    name = iox2.ServiceName.new(CONFIG_SERVICE)
    while True:
        try:
            board = (
                node_.service_builder(name)
                .blackboard_opener(ctypes.c_uint32)
                .max_readers(BOARD_PORTS)
                .max_nodes(BOARD_PORTS)
                .open()
            )
        except Exception:  # not there (yet), or being created
            if time.monotonic() - start >= timeout_s or stop():
                return None
            time.sleep(0.02)
            if stop():
                return None
            continue
        with _cannot("create a reader of the configuration blackboard"):
            reader = board.reader_builder().create()
        with _cannot("read the configuration entry of the blackboard"):
            entry = reader.entry(ctypes.c_uint32(CONFIG_KEY), RunConfig)
            return entry.get().decode_as(RunConfig)


def process_alive(pid: int) -> bool:
    """Whether process ``pid`` exists (signal 0) and has not exited, as ``ipc::process_alive``:
    one that exited but is not yet reaped by its parent (a zombie) counts as gone."""
    if pid == 0:
        return False
    try:
        os.kill(pid, 0)
    except OSError:
        return False
    try:
        with open(f"/proc/{pid}/stat") as f:
            state = f.read().rsplit(")", 1)[1].split()[0]
    except (OSError, IndexError):
        return True
    return state not in ("Z", "X")


class LockHolder:
    """Who holds an agent lock: a pid and a host (empty when the file names none)."""

    def __init__(self, pid: int, host: str):
        self.pid = pid
        self.host = host

    def __str__(self) -> str:
        return f"pid {self.pid}" + (f" on host {self.host}" if self.host else "")

    def __repr__(self) -> str:
        return f"LockHolder(pid={self.pid}, host={self.host!r})"


def lock_path(domain: str, robot_id: int) -> str:
    """``<iceoryx2 root>/<prefix>agent-<id>.lock``: robot ``robot_id``'s lock in ``domain``."""
    root = config(domain).global_cfg.root_path.to_string()
    return os.path.join(root, f"{prefix(domain)}agent-{robot_id}.lock")


class AgentLock:
    """The one agent process that drives a robot holds this: an exclusive ``flock`` on the lock
    file, which the kernel releases when the process ends however it ends. The file holds
    ``"<pid> <host>"``, the same lock and file as the Rust agent's (``ipc::lock_agent``), so an
    agent of either language refuses a second one of either language."""

    def __init__(self, fd: int, path: str):
        self.fd = fd
        self.path = path

    def release(self) -> None:
        if self.fd >= 0:
            os.close(self.fd)
            self.fd = -1


def lock_agent(domain: str, robot_id: int, pid: int = None, host: str = None):
    """Takes robot ``robot_id``'s lock in ``domain``: an AgentLock, or the LockHolder of the
    process that has it already."""
    pid = os.getpid() if pid is None else pid
    host = socket.gethostname() if host is None else host
    path = lock_path(domain, robot_id)
    root = os.path.dirname(path)
    try:
        os.makedirs(root, exist_ok=True)
    except OSError as e:
        raise IpcError(f"cannot create the folder of {path}: {e}") from e
    try:
        # Owner only, like iceoryx2's own files (and the Rust agent's), never through a link.
        fd = os.open(path, os.O_RDWR | os.O_CREAT | os.O_CLOEXEC | os.O_NOFOLLOW, 0o600)
    except OSError as e:
        raise IpcError(f"cannot open the agent lock file {path}: {e}") from e
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError:
        try:
            text = os.read(fd, 4096).decode("utf-8", "replace")
        finally:
            os.close(fd)
        words = text.split()
        held_by = int(words[0]) if words and words[0].isdigit() and int(words[0]) < 2**32 else 0
        return LockHolder(held_by, words[1] if len(words) > 1 else "")
    try:
        os.fchmod(fd, 0o600)
        os.ftruncate(fd, 0)
        os.lseek(fd, 0, os.SEEK_SET)
        os.write(fd, f"{pid} {host}".encode())
    except OSError as e:
        os.close(fd)
        raise IpcError(f"cannot write the agent lock file {path}: {e}") from e
    return AgentLock(fd, path)


def is_interrupt(e: Exception) -> bool:
    """Whether an iceoryx2 wait failed only because a signal interrupted it (EINTR)."""
    return "InterruptSignal" in str(e) or getattr(e, "errno", None) == errno.EINTR
