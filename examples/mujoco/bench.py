"""Bench of MuJoCo as the plant's model, beside the built-in dynamic plant, in one invocation:

1. CPU per tick at 20 Hz (realtime runs of scenarios/dynamic.toml): the MuJoCo model process's,
   and the plant process's with either model, from /proc/<pid>/task/*/schedstat (ns of CPU)
   sampled once a second after a warm-up; the median and p90 over the one-second windows, and
   the whole steady span from /proc/<pid>/stat's utime + stime as a check.
2. The lockstep cycle rate, ticks/s, of the same scenario on either model, runs interleaved: from
   the launcher's live status lines (tick 0 and the last tick, stamped as they arrive), so the
   processes' start and the run folder's report afterwards are not counted; the median of the
   repeats and the ratio.

    target/py-venv/bin/python examples/mujoco/bench.py [--repeats 3] [--realtime-s 20]

Needs a built launch (``cargo build --release``; or --launch) and the test venv's MuJoCo.
"""

import argparse
import os
import pathlib
import re
import shlex
import statistics
import subprocess
import sys
import tempfile
import threading
import time
import uuid

HERE = pathlib.Path(__file__).resolve().parent
ROOT = HERE.parents[1]
SCENARIO = ROOT / "scenarios" / "dynamic.toml"
STATUS = re.compile(r"tick\s+(\d+)/(\d+)")
#: How long a bench run may take before it is killed, s.
RUN_TIMEOUT_S = 600.0


def children_of(pid):
    """Every descendant's pid of `pid`."""
    parents = {}
    for entry in os.listdir("/proc"):
        if not entry.isdigit():
            continue
        try:
            with open(f"/proc/{entry}/stat") as f:
                text = f.read()
        except OSError:
            continue
        parents.setdefault(int(text[text.rindex(")") + 2:].split()[1]), []).append(int(entry))
    out, todo = [], [pid]
    while todo:
        for c in parents.get(todo.pop(), []):
            out.append(c)
            todo.append(c)
    return out


def cmdline(pid):
    try:
        with open(f"/proc/{pid}/cmdline", "rb") as f:
            return f.read().replace(b"\0", b" ").decode(errors="replace")
    except OSError:
        return ""


def schedstat_ns(pid):
    """CPU time of all of pid's threads so far, ns (None once it is gone)."""
    total = 0
    try:
        for task in os.listdir(f"/proc/{pid}/task"):
            with open(f"/proc/{pid}/task/{task}/schedstat") as f:
                total += int(f.read().split()[0])
    except (OSError, ValueError, IndexError):
        return None
    return total


def stat_cpu_s(pid):
    """utime + stime of pid, s (None once it is gone)."""
    try:
        with open(f"/proc/{pid}/stat") as f:
            text = f.read()
    except OSError:
        return None
    fields = text[text.rindex(")") + 2:].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def launch_args(launch, mode, duration_s, out, model):
    args = [launch, "--scenario", str(SCENARIO), "--mode", mode, "--duration", str(duration_s), "--no-plots",
            "--no-mcap", "--out", str(out), "--domain", f"mjbench-{uuid.uuid4().hex[:10]}"]
    if model is not None:
        args += ["--plant-model", model]
    return args


def run(args, on_line=None):
    """Runs `args`, calling on_line(stamp_s, line) for each line of its output; returns the
    process's exit code and its output."""
    p = subprocess.Popen(args, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, bufsize=1)
    lines = []
    killer = threading.Timer(RUN_TIMEOUT_S, p.kill)
    killer.start()
    try:
        for line in p.stdout:
            stamp = time.monotonic()
            lines.append(line)
            if on_line:
                on_line(stamp, line, p.pid)
        code = p.wait()
    finally:
        killer.cancel()
        if p.poll() is None:
            p.kill()
            p.wait()
    if code != 0:
        raise RuntimeError(f"{shlex.join(args)} failed ({code}):\n{''.join(lines[-20:])}")
    return "".join(lines)


def lockstep_rate(launch, model, duration_s, tmp):
    """Ticks per second between tick 0's status line and the last tick's."""
    seen = []

    def on_line(stamp, line, _pid):
        m = STATUS.search(line)
        if m:
            seen.append((stamp, int(m.group(1)), int(m.group(2))))

    run(launch_args(launch, "lockstep", duration_s, tmp / f"ls-{uuid.uuid4().hex[:6]}", model), on_line)
    first = next(s for s in seen if s[1] == 0)
    last = next(s for s in seen if s[1] == s[2])
    return (last[1] - first[1]) / (last[0] - first[0])


def realtime_cpu(launch, model, duration_s, tmp, warmup_s=2.0):
    """ms of CPU per tick of the plant process and (with a model) the model process, per
    one-second window of a 20 Hz run: {name: [ms per tick, ...]} and the stat-based means."""
    samples = {"plant": [], "model": []}
    pids = {}
    stop = threading.Event()

    def sampler(launch_pid):
        deadline = time.monotonic() + 30.0
        while not stop.is_set() and time.monotonic() < deadline and len(pids) < (2 if model else 1):
            for c in children_of(launch_pid):
                text = cmdline(c)
                if model and "model.py" in text and "model" not in pids:
                    pids["model"] = c
                elif text.split(" ")[0].endswith("/plant") and "plant" not in pids:
                    pids["plant"] = c
            time.sleep(0.05)
        time.sleep(warmup_s)
        t0 = time.monotonic()
        prev = {name: (t0, schedstat_ns(pid), stat_cpu_s(pid)) for name, pid in pids.items()}
        first = dict(prev)
        while not stop.wait(1.0):
            now = time.monotonic()
            for name, pid in pids.items():
                ns, cpu = schedstat_ns(pid), stat_cpu_s(pid)
                if ns is None or cpu is None or prev[name][1] is None:
                    continue
                ticks = (now - prev[name][0]) * 20.0
                samples[name].append((ns - prev[name][1]) / 1e6 / ticks)
                prev[name] = (now, ns, cpu)
        for name in pids:
            t, _, cpu = prev[name]
            if first[name][2] is not None and t > first[name][0]:
                samples[name + "_stat"] = 1000.0 * (cpu - first[name][2]) / ((t - first[name][0]) * 20.0)

    started = []

    def on_line(_stamp, line, pid):
        if not started:
            started.append(threading.Thread(target=sampler, args=(pid,), daemon=True))
            started[0].start()
        m = STATUS.search(line)
        if m and m.group(1) == m.group(2):
            stop.set()  # the last tick: the processes are ending

    run(launch_args(launch, "realtime", duration_s, tmp / f"rt-{uuid.uuid4().hex[:6]}", model), on_line)
    stop.set()
    if started:
        started[0].join(timeout=10.0)
    return samples


def p90(xs):
    xs = sorted(xs)
    return xs[min(len(xs) - 1, int(0.9 * len(xs)))]


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--launch", default=str(ROOT / "target" / "release" / "launch"))
    ap.add_argument("--python", default=sys.executable, help="the model program's interpreter")
    ap.add_argument("--repeats", type=int, default=3, help="lockstep runs of each model (1..20)")
    ap.add_argument("--realtime-s", type=float, default=20.0, help="each realtime run's length, s (5..600)")
    a = ap.parse_args(argv)
    if not 1 <= a.repeats <= 20:
        ap.error(f"--repeats {a.repeats}: 1 to 20")
    if not 5.0 <= a.realtime_s <= 600.0:
        ap.error(f"--realtime-s {a.realtime_s}: 5 to 600")
    model = shlex.join([a.python, str(HERE / "model.py")])
    with tempfile.TemporaryDirectory(prefix="mujoco-bench-") as tmp:
        tmp = pathlib.Path(tmp)
        print(f"realtime 20 Hz, {a.realtime_s:g} s each, CPU per tick (ms), median / p90 of 1 s windows:")
        builtin = realtime_cpu(a.launch, None, a.realtime_s, tmp)
        mj = realtime_cpu(a.launch, model, a.realtime_s, tmp)
        rows = [("built-in dynamic: plant", builtin["plant"], builtin.get("plant_stat")),
                ("mujoco: plant", mj["plant"], mj.get("plant_stat")),
                ("mujoco: model process", mj["model"], mj.get("model_stat"))]
        for name, xs, whole in rows:
            if not xs:
                raise RuntimeError(f"{name}: no sample (the process was not found)")
            print(f"  {name:<26} {statistics.median(xs):8.3f} / {p90(xs):8.3f}   "
                  f"(/proc stat over the run: {whole:.3f})")
        print(f"lockstep, {a.repeats} runs of each interleaved, ticks/s between tick 0 and the last:")
        rates = {"built-in": [], "mujoco": []}
        for _ in range(a.repeats):
            rates["built-in"].append(lockstep_rate(a.launch, None, 300.0, tmp))
            rates["mujoco"].append(lockstep_rate(a.launch, model, 60.0, tmp))
        for name, xs in rates.items():
            print(f"  {name:<10} median {statistics.median(xs):9.1f}   ({', '.join(f'{x:.1f}' for x in xs)})")
        ratio = statistics.median(rates["built-in"]) / statistics.median(rates["mujoco"])
        print(f"  built-in / mujoco: {ratio:.1f}x; mujoco's model costs "
              f"{1000.0 / statistics.median(rates['mujoco']) - 1000.0 / statistics.median(rates['built-in']):.3f} "
              "ms per lockstep tick more")
    return 0


if __name__ == "__main__":
    sys.exit(main())
