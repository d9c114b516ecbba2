"""The agent lock: the Rust agent's file, format and flock."""

import os
import socket
import uuid

import pytest

from formation import ipc


@pytest.fixture
def domain():
    d = f"pyt-{uuid.uuid4().hex[:12]}"
    yield d
    for robot in (1, 2, 3):
        try:
            os.remove(ipc.lock_path(d, robot))
        except FileNotFoundError:
            pass


def test_the_lock_file_is_where_the_rust_agent_puts_it(domain):
    # `<iceoryx2 root>/<prefix>agent-<id>.lock` with the domain's prefix `iox2_<domain>.`.
    assert ipc.lock_path(domain, 2) == f"/tmp/iceoryx2/iox2_{domain}.agent-2.lock"


def test_one_holder_per_robot_named_by_pid_and_host(domain):
    lock = ipc.lock_agent(domain, 2)
    assert isinstance(lock, ipc.AgentLock)
    with open(ipc.lock_path(domain, 2)) as f:
        assert f.read() == f"{os.getpid()} {socket.gethostname()}"
    # flock is per open file: a second open of the file is refused, even in this process.
    held = ipc.lock_agent(domain, 2)
    assert isinstance(held, ipc.LockHolder)
    assert (held.pid, held.host) == (os.getpid(), socket.gethostname())
    assert str(held) == f"pid {os.getpid()} on host {socket.gethostname()}"
    # Another robot's lock is another file.
    other = ipc.lock_agent(domain, 3)
    assert isinstance(other, ipc.AgentLock)
    lock.release()
    again = ipc.lock_agent(domain, 2)
    assert isinstance(again, ipc.AgentLock)
    again.release()
    other.release()


def test_a_holder_without_a_host_and_a_bridge_holder(domain):
    # A bridge writes the remote agent's pid and host (`lock_agent_for`); the text is the same.
    lock = ipc.lock_agent(domain, 1, pid=4242, host="robot-7")
    assert str(ipc.lock_agent(domain, 1)) == "pid 4242 on host robot-7"
    lock.release()
    lock = ipc.lock_agent(domain, 1, pid=4242, host="")
    assert str(ipc.lock_agent(domain, 1)) == "pid 4242"
    lock.release()


def test_a_stale_file_of_an_ended_process_is_taken_over(domain):
    path = ipc.lock_path(domain, 2)
    os.makedirs(os.path.dirname(path), exist_ok=True)
    with open(path, "w") as f:
        f.write("999999999 elsewhere-and-longer")
    lock = ipc.lock_agent(domain, 2)
    assert isinstance(lock, ipc.AgentLock)
    with open(path) as f:
        assert f.read() == f"{os.getpid()} {socket.gethostname()}"
    lock.release()


def test_domains_follow_the_rule():
    assert ipc.check_domain("a-b_C9") == "a-b_C9"
    for bad in ["", "a.b", "a/b", "ä", "x" * 33]:
        with pytest.raises(ipc.InvalidDomain):
            ipc.check_domain(bad)
    assert ipc.prefix("a") == "iox2_a."


def test_an_exited_process_not_yet_reaped_is_not_alive():
    """A killed launcher that its parent has not waited for yet is gone, as in ``ipc::process_alive``."""
    import subprocess
    import time

    running = subprocess.Popen(["sleep", "30"])
    assert ipc.process_alive(running.pid)
    done = subprocess.Popen(["true"])
    deadline = time.monotonic() + 10
    while ipc.process_alive(done.pid) and time.monotonic() < deadline:
        time.sleep(0.01)
    assert not ipc.process_alive(done.pid), "a zombie counted as alive"
    assert os.path.exists(f"/proc/{done.pid}"), "still a zombie, not reaped"
    done.wait()
    running.kill()
    running.wait()
    assert not ipc.process_alive(running.pid) and not ipc.process_alive(0)
