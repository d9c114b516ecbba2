"""End to end against the built Rust binaries: the Python paper agent in real runs of `launch`.

Skipped unless FORMATION_BIN_DIR names a folder with built `launch`, `plant` and `agent` (for
example target/release after `cargo build --release`). Two ways to put a Python agent in a run:

* An `agent` wrapper: a bin folder whose `plant` is the real one and whose `agent` runs the
  Python agent for some robots and the Rust one for the others; the launcher starts, supervises
  and restarts it like any agent (``FORMATION_BIN_DIR`` of the launcher points there).
* `launch --remote 2`: the launcher starts no agent for robot 2 and waits for one to join (it
  would start the Zenoh bridge for it; a stand-in `bridge` that only sleeps is put there). The
  test starts the Python agent itself, so it sees its exit code, stderr and CPU time.

Every run has its own domain `pyt-<random>`; the files of domains a test leaves behind (a
killed launcher) are removed by the fixture.
"""

import csv
import glob
import json
import os
import re
import shutil
import signal
import socket
import subprocess
import sys
import time
import uuid

import pytest

from conftest import PAPER_AGENT, PYTHON_DIR, bin_dir

BIN = bin_dir()
pytestmark = pytest.mark.skipif(
    BIN is None,
    reason="end-to-end: set FORMATION_BIN_DIR to a folder with built launch, plant and agent "
    "(cargo build --release, then FORMATION_BIN_DIR=target/release)",
)

HOST = socket.gethostname()

BODY_SCENARIO = """
name = "pyt-body"
duration_s = 12.0
[sensing]
noise_std_m = 0.02
delay_ticks = 2
dropout = 0.1
frame = "body"
heading_noise_std_rad = 0.01
seed = 7
[[robots]]
pose = [0.0, 0.0, 0.0]
[[robots]]
pose = [5.0, 0.0, 1.5707963267948966]
[[robots]]
pose = [2.2, 5.3, 3.141592653589793]
[[edges]]
between = [1, 2]
distance = 1.0
[[edges]]
between = [2, 3]
distance = 2.0
[[edges]]
between = [3, 1]
distance = 1.7320508075688772
"""

HEXAGON_SCENARIO = """
name = "pyt-hexagon"
duration_s = 15.0
shape = [[1.5, 0.0], [0.75, 1.299038], [-0.75, 1.299038], [-1.5, 0.0], [-0.75, -1.299038], [0.75, -1.299038]]
[plant]
model = "dynamic"
mass_kg = 9.0
wheel_radius_m = 0.0975
velocity_gain = 2.0
max_torque_nm = 3.0
substep_s = 0.005
[[robots]]
pose = [2.5724, 0.5762, 1.8431]
[[robots]]
pose = [0.7774, 1.9328, 2.0229]
[[robots]]
pose = [-1.2950, 1.0566, -0.0940]
[[robots]]
pose = [-1.5724, -1.1762, -1.4978]
[[robots]]
pose = [0.2226, -2.5328, -3.1388]
[[robots]]
pose = [2.2950, -1.6566, 1.0230]
"""


def env():
    e = dict(os.environ)
    e["PYTHONPATH"] = str(PYTHON_DIR) + (os.pathsep + e["PYTHONPATH"] if e.get("PYTHONPATH") else "")
    e.pop("FORMATION_BIN_DIR", None)
    return e


def remove_domain_files(domain):
    """What a run of ``domain`` left in /dev/shm and the iceoryx2 root (a killed launcher's)."""
    pre = f"iox2_{domain}."
    for d in ["/dev/shm", "/tmp/iceoryx2", "/tmp/iceoryx2/services", "/tmp/iceoryx2/nodes"]:
        for path in glob.glob(os.path.join(glob.escape(d), glob.escape(pre) + "*")):
            if os.path.isfile(path):
                os.remove(path)
    for node_dir in glob.glob("/tmp/iceoryx2/nodes/*/"):
        for path in glob.glob(os.path.join(glob.escape(node_dir), glob.escape(pre) + "*")):
            os.remove(path)
        try:
            os.rmdir(node_dir)  # only when empty
        except OSError:
            pass


_started = []  # agents a test started, ended by the fixture if the test did not


def _end_started():
    ended = False
    while _started:
        p = _started.pop()
        if p.poll() is None:
            p.kill()
            ended = True
        p.communicate()
    return ended


@pytest.fixture
def domain():
    d = f"pyt-{uuid.uuid4().hex[:10]}"
    yield d
    if _end_started():
        time.sleep(0.3)
    remove_domain_files(d)


def wrapper_bins(folder, python_ids, log):
    """A bin folder whose `agent` runs the Python paper agent for ``python_ids``."""
    folder.mkdir(parents=True, exist_ok=True)
    os.symlink(BIN / "plant", folder / "plant")
    cases = "|".join(f'*" --id {i} "*' for i in python_ids)
    (folder / "agent").write_text(
        "#!/bin/sh\n"
        f'case " $* " in\n  {cases}) echo "$$ $*" >> "{log}"; exec "{sys.executable}" "{PAPER_AGENT}" "$@" ;;\nesac\n'
        f'exec "{BIN / "agent"}" "$@"\n'
    )
    (folder / "agent").chmod(0o755)
    return folder


def remote_bins(folder):
    """A bin folder for `launch --remote`: the real plant and agent, a `bridge` that only sleeps."""
    folder.mkdir(parents=True, exist_ok=True)
    os.symlink(BIN / "plant", folder / "plant")
    os.symlink(BIN / "agent", folder / "agent")
    (folder / "bridge").write_text("#!/bin/sh\nexec sleep 600\n")
    (folder / "bridge").chmod(0o755)
    return folder


def launch_args(domain, out, *extra):
    return [str(BIN / "launch"), "--domain", domain, "--out", str(out), "--quiet", "--no-plots", "--no-mcap", *extra]


def run_launch(bins, domain, out, *extra, timeout=120):
    e = env()
    if bins is not None:
        e["FORMATION_BIN_DIR"] = str(bins)
    return subprocess.run(launch_args(domain, out, *extra), env=e, capture_output=True, text=True, timeout=timeout)


class Remote:
    """`launch --remote 2` in the background: the test starts robot 2's agent."""

    def __init__(self, tmp, domain, duration, *extra, robots="2"):
        key = tmp / "key"
        key.write_text("user:0123456789abcdef-python\n")
        key.chmod(0o600)
        self.out = tmp / "run"
        e = env()
        e["FORMATION_BIN_DIR"] = str(remote_bins(tmp / "bin-remote"))
        self.domain = domain
        args = launch_args(domain, self.out, "--mode", "realtime", "--duration", str(duration), *extra)
        args += ["--remote", robots, "--listen", "tcp/127.0.0.1:9", "--key-file", str(key)]
        self.proc = subprocess.Popen(args, env=e, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)

    def wait(self, timeout=60):
        out, err = self.proc.communicate(timeout=timeout)
        return self.proc.returncode, out, err

    def kill(self):
        if self.proc.poll() is None:
            self.proc.kill()
            self.proc.communicate()
            time.sleep(0.3)  # its plant and bridge end on the parent-death signal


@pytest.fixture
def remote(tmp_path, domain):
    runs = []

    def start(duration, *extra, **kw):
        r = Remote(tmp_path, domain, duration, *extra, **kw)
        runs.append(r)
        return r

    yield start
    for r in runs:
        r.kill()


def python_agent(robot, domain, script=PAPER_AGENT):
    p = subprocess.Popen(
        [sys.executable, str(script), "--id", str(robot), "--domain", domain],
        env=env(),
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    _started.append(p)
    return p


def rust_agent(robot, domain):
    p = subprocess.Popen(
        [str(BIN / "agent"), "--id", str(robot), "--domain", domain],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    _started.append(p)
    return p


def finish(proc, timeout=30):
    out, err = proc.communicate(timeout=timeout)
    return proc.returncode, err


def poses(run_dir):
    with open(run_dir / "poses.csv") as f:
        return list(csv.DictReader(f))


def cpu_ns(pid):
    """CPU time of process ``pid`` so far, ns (/proc/PID/schedstat), and utime+stime in clock
    ticks (/proc/PID/stat)."""
    with open(f"/proc/{pid}/schedstat") as f:
        on_cpu = int(f.read().split()[0])
    with open(f"/proc/{pid}/stat") as f:
        fields = f.read().rsplit(")", 1)[1].split()
    return on_cpu, int(fields[11]) + int(fields[12])


def wait_for(predicate, timeout, what):
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if predicate():
            return
        time.sleep(0.05)
    raise AssertionError(f"timed out waiting for {what}")


def agent_joined(domain, robot, pid=None):
    """Whether an agent (``pid``, or any live process) holds robot ``robot``'s lock: the lock
    file names its holder once it has joined. (Only read: probing the flock could refuse the
    agent in the instant it takes it.)"""
    from formation import ipc

    try:
        with open(ipc.lock_path(domain, robot)) as f:
            words = f.read().split()
    except FileNotFoundError:
        return False
    if len(words) < 1 or not words[0].isdigit():
        return False
    holder = int(words[0])
    return holder == pid if pid is not None else os.path.exists(f"/proc/{holder}")


# --- the same trajectories as the all-Rust run ------------------------------------------------


@pytest.mark.parametrize(
    "name, scenario, python_ids",
    [
        ("paper", None, [2]),
        ("body-noisy-delayed-lossy", BODY_SCENARIO, [2]),
        ("hexagon-dynamic", HEXAGON_SCENARIO, [2, 5]),
    ],
)
def test_python_agents_drive_the_robots_exactly_as_the_rust_ones(tmp_path, name, scenario, python_ids):
    extra = ["--mode", "lockstep"]
    if scenario is not None:
        (tmp_path / "scenario.toml").write_text(scenario)
        extra += ["--scenario", str(tmp_path / "scenario.toml")]
    log = tmp_path / "python-agents.log"
    runs = {}
    for kind, bins in [("rust", None), ("mixed", wrapper_bins(tmp_path / "bin-py", python_ids, log))]:
        d = f"pyt-{uuid.uuid4().hex[:10]}"
        try:
            r = run_launch(bins, d, tmp_path / kind, *extra)
        finally:
            remove_domain_files(d)
        assert r.returncode == 0, (kind, r.stdout, r.stderr)
        runs[kind] = poses(tmp_path / kind)
    started = log.read_text().splitlines()
    assert sorted(int(line.split("--id ")[1].split()[0]) for line in started) == python_ids
    rust, mixed = runs["rust"], runs["mixed"]
    assert len(rust) == len(mixed) > 100
    worst = 0.0
    for a, b in zip(rust, mixed):
        assert (a["tick"], a["robot"]) == (b["tick"], b["robot"])
        assert b["command"] == "fresh", b
        for k in ("x", "y", "theta"):
            worst = max(worst, abs(float(a[k]) - float(b[k])))
        assert a["v_left"] == b["v_left"] and a["v_right"] == b["v_right"], (a, b)
    assert worst <= 1e-9
    # Operation for operation the same arithmetic: the very same bits.
    assert rust == mixed


# --- joining, leaving, signals ------------------------------------------------------------------


def test_joins_survives_a_pause_and_leaves_at_the_stop(remote, domain):
    run = remote(8)
    agent = python_agent(2, domain)
    wait_for(lambda: agent_joined(domain, 2, agent.pid), 15, "the Python agent to join")
    time.sleep(2.0)
    os.kill(agent.pid, signal.SIGSTOP)
    time.sleep(1.0)
    os.kill(agent.pid, signal.SIGCONT)
    code, err = finish(agent)
    assert (code, err) == (0, "")
    rc, out, lerr = run.wait()
    assert rc == 0, (out, lerr)
    rows = [r for r in poses(run.out) if r["robot"] == "2"]
    sources = [r["command"] for r in rows]
    assert sources.count("fresh") > 0.7 * len(rows)
    assert "held" in sources or "stopped" in sources  # the pause
    assert all(s == "fresh" for s in sources[-40:])  # back after it, to the end


def test_cpu_per_tick_at_20_hz(remote, domain, capsys):
    run = remote(10)
    agent = python_agent(2, domain)
    wait_for(lambda: agent_joined(domain, 2, agent.pid), 15, "the Python agent to join")
    time.sleep(1.0)
    t0, (ns0, j0) = time.monotonic(), cpu_ns(agent.pid)
    time.sleep(7.0)
    t1, (ns1, j1) = time.monotonic(), cpu_ns(agent.pid)
    assert finish(agent) == (0, "")
    assert run.wait()[0] == 0
    ticks = (t1 - t0) * 20.0
    per_tick_us = (ns1 - ns0) / ticks / 1e3
    with capsys.disabled():
        print(f"\nPython agent CPU: {per_tick_us:.0f} us per tick at 20 Hz "
              f"(schedstat; /proc/PID/stat: {(j1 - j0) * 1e6 / os.sysconf('SC_CLK_TCK') / ticks:.0f} us)")
    assert per_tick_us < 5000


def test_sigint_and_sigterm_end_it_cleanly_and_another_joins_mid_run(remote, domain):
    run = remote(30)
    first = python_agent(2, domain)
    wait_for(lambda: agent_joined(domain, 2, first.pid), 15, "the first agent to join")
    time.sleep(0.5)
    first.send_signal(signal.SIGINT)
    t = time.monotonic()
    assert finish(first) == (0, "")
    assert time.monotonic() - t < 1.5
    second = python_agent(2, domain)  # mid-run: the launcher is ticking
    wait_for(lambda: agent_joined(domain, 2, second.pid), 15, "the second agent to join")
    time.sleep(1.5)
    second.send_signal(signal.SIGTERM)
    assert finish(second) == (0, "")
    run.proc.send_signal(signal.SIGINT)
    rc, out, err = run.wait()
    assert rc == 130, (out, err)
    sources = [r["command"] for r in poses(run.out) if r["robot"] == "2"]
    # fresh (the first agent), held or stopped (none), fresh again (the second)
    runs = [s == "fresh" for s in sources]
    changes = sum(1 for a, b in zip(runs, runs[1:]) if a != b)
    assert runs[0] and changes >= 2 and runs.count(True) > 25, sources


def test_leaves_when_the_launcher_is_gone(remote, domain):
    run = remote(30)
    agent = python_agent(2, domain)
    wait_for(lambda: agent_joined(domain, 2, agent.pid), 15, "the agent to join")
    time.sleep(0.5)
    run.proc.kill()
    run.proc.communicate()
    t = time.monotonic()
    assert finish(agent, timeout=10) == (0, "")
    assert time.monotonic() - t < 3.0


def test_an_exception_in_control_ends_it_with_the_traceback(remote, domain, tmp_path):
    script = tmp_path / "failing_agent.py"
    script.write_text(
        "import formation\n\n"
        "def control(s):\n"
        "    if s.tick >= 5:\n"
        "        raise RuntimeError('control failed on purpose')\n"
        "    return (0.0, 0.0)\n\n"
        "formation.run_agent(control)\n"
    )
    run = remote(3)
    code, err = finish(python_agent(2, domain, script))
    assert code == 1
    assert "Traceback (most recent call last)" in err
    assert "RuntimeError: control failed on purpose" in err
    assert "agent 2: error:" in err
    run.proc.send_signal(signal.SIGINT)
    run.wait()


# --- refusals, with the Rust agent's words --------------------------------------------------------

DUPLICATE = re.compile(
    r"agent 2: error: agent 2 is already running in domain `(?P<d>[^`]+)` \(pid (?P<pid>\d+) on host (?P<host>\S+)\); "
    r"two controllers must never drive one robot\n"
)


def test_a_second_agent_2_of_either_language_is_refused_alike(remote, domain, tmp_path):
    run = remote(30)
    python = python_agent(2, domain)
    wait_for(lambda: agent_joined(domain, 2, python.pid), 15, "the Python agent to join")
    code, rust_says = finish(rust_agent(2, domain))
    assert code == 1
    m = DUPLICATE.fullmatch(rust_says)
    assert m, rust_says
    assert (m["d"], int(m["pid"]), m["host"]) == (domain, python.pid, HOST)
    code, python_says = finish(python_agent(2, domain))
    assert code == 1
    assert python_says == rust_says  # the same holder, the same words
    python.send_signal(signal.SIGTERM)
    assert finish(python) == (0, "")
    run.proc.send_signal(signal.SIGINT)
    run.wait()
    # And the other way round: a Rust agent 2 started by the launcher refuses the Python one.
    d2 = f"pyt-{uuid.uuid4().hex[:10]}"
    try:
        e = env()
        launcher = subprocess.Popen(
            launch_args(d2, tmp_path / "rust-run", "--mode", "realtime", "--duration", "30"),
            env=e, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
        )
        try:
            wait_for(lambda: agent_joined(d2, 2), 15, "the Rust agent to join")
            code, says = finish(python_agent(2, d2))
            assert code == 1
            m = DUPLICATE.fullmatch(says)
            assert m and m["d"] == d2 and m["host"] == HOST, says
        finally:
            launcher.send_signal(signal.SIGINT)
            launcher.communicate(timeout=30)
    finally:
        remove_domain_files(d2)


def test_an_unknown_id_and_no_run_are_said_as_the_rust_agent_says_them(remote, domain):
    run = remote(30)
    python = python_agent(2, domain)
    wait_for(lambda: agent_joined(domain, 2, python.pid), 15, "the Python agent to join")
    py_code, py_says = finish(python_agent(4, domain))
    rs_code, rs_says = finish(rust_agent(4, domain))
    assert (py_code, py_says) == (rs_code, rs_says) == (1, f"agent 4: error: `--id 4`: the run in domain `{domain}` has robots 1 to 3\n")
    python.send_signal(signal.SIGTERM)
    finish(python)
    run.proc.send_signal(signal.SIGINT)
    run.wait()
    nowhere = f"pyt-{uuid.uuid4().hex[:10]}"
    try:
        py, rs = python_agent(2, nowhere), rust_agent(2, nowhere)
        py_code, py_says = finish(py, timeout=30)
        rs_code, rs_says = finish(rs, timeout=30)
    finally:
        remove_domain_files(nowhere)
    expected = f"agent 2: error: no run is live in domain `{nowhere}` (waited 10s for its launcher)\n"
    assert (py_code, py_says) == (rs_code, rs_says) == (1, expected)


def test_the_launcher_restarts_a_killed_python_agent(tmp_path, domain):
    # Lockstep, so that what is asserted does not hang on how fast a new Python starts on a
    # loaded machine: the back-off is counted in ticks (2 s: 40) and the launcher awaits the
    # restarted agent, whose first tick is then the restart's.
    log = tmp_path / "python-agents.log"
    bins = wrapper_bins(tmp_path / "bin-py", [2], log)
    r = run_launch(bins, domain, tmp_path / "run", "--mode", "lockstep", "--duration", "6", "--kill", "2@20",
                   "--restart-backoff", "2")
    assert r.returncode == 0, (r.stdout, r.stderr)
    assert len(log.read_text().splitlines()) == 2  # started, killed at tick 20, started again
    summary = json.loads((tmp_path / "run" / "summary.json").read_text())
    assert summary["restarts"] == [0, 1, 0], summary
    sources = [row["command"] for row in poses(tmp_path / "run") if row["robot"] == "2"]
    assert len(sources) == 121, sources
    # Driving before the kill; then without commands through the back-off (held, then
    # stopped); then driving again, every tick to the end.
    gap_end = next(k for k in range(20, len(sources)) if sources[k] == "fresh")
    assert sources[:20] == ["fresh"] * 20, sources
    assert gap_end >= 20 + 40 and all(s != "fresh" for s in sources[20:gap_end]), sources
    assert sources[gap_end:] == ["fresh"] * (len(sources) - gap_end), sources


def test_a_futex_event_run_refuses_the_python_agent_with_a_sentence(tmp_path, domain):
    # iceoryx2's Python binding has socket events only: in a run with futex events the Python
    # agent reads the run's kind from the blackboard and leaves at once, saying why (exit 1), so
    # the launcher stops before tick 0 instead of waiting for commands that never come.
    log = tmp_path / "python-agents.log"
    start = time.monotonic()
    r = run_launch(wrapper_bins(tmp_path / "bin-py", [2], log), domain, tmp_path / "run",
                   "--mode", "lockstep", "--events", "futex", "--restart", "never", timeout=60)
    assert r.returncode == 1, (r.stdout, r.stderr)
    assert time.monotonic() - start < 10, "refused, not timed out"
    assert (f"agent 2: error: the run in domain `{domain}` uses futex events, which this process cannot speak: "
            "iceoryx2's Python binding has only socket events; start the run with --events socket") in r.stderr, r.stderr
    assert "agent 2 exited before the run started" in r.stderr, r.stderr
