#!/usr/bin/env python3
"""Starts the ROS 2 graph of one training run -- khepera_sim, cfcs_brain and the orchestrator --
waits for the orchestrator, then stops the nodes cleanly (SIGINT, then SIGKILL after a grace
period) and draws the figures with `cfcs figures`. Exits non-zero if any part failed.
"""

import argparse
import os
import signal
import subprocess
import sys
import time

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)


def pin_cpus(spec, allowed):
    """The (simulator, brain) CPUs that `--pin SPEC` asks for, of the CPUs `allowed` to this
    process: "auto", the first two of them (the one, twice, if only one is allowed), or "A,B".
    A ValueError names a CPU outside `allowed` or a malformed SPEC."""
    allowed = sorted(allowed)
    if spec == "auto":
        return allowed[0], allowed[min(1, len(allowed) - 1)]
    try:
        a, b = (int(x) for x in spec.split(","))
    except ValueError:
        raise ValueError(f"--pin {spec!r}: expected auto or two CPU numbers, A,B") from None
    for c in (a, b):
        if c not in allowed:
            raise ValueError(f"--pin {spec}: CPU {c} is not one this launcher may run on "
                             f"({','.join(map(str, allowed))})")
    return a, b


def start(cmd, log, max_memory_mb=0, cpu=None):
    """Starts a node; with `max_memory_mb`, under that address-space limit (RLIMIT_AS), so that
    an allocation a hostile datagram asks for fails at once instead of taking the machine's
    memory (docs/UPSTREAM.md, RustDDS's DATA_FRAG); with `cpu`, pinned to that CPU (its
    threads, RustDDS's included, inherit it)."""
    def limit():
        if max_memory_mb:
            import resource
            b = max_memory_mb << 20
            resource.setrlimit(resource.RLIMIT_AS, (b, b))
        if cpu is not None:
            os.sched_setaffinity(0, {cpu})
    return subprocess.Popen(cmd, stdout=log, stderr=subprocess.STDOUT, start_new_session=True,
                            preexec_fn=limit)


def wait_up(p, log_path, deadline, after=0):
    """Whether the node process `p` logged its "up:" line (its endpoints exist) to `log_path`
    (after the `after`-th restart marker) before it exited or `deadline` (time.monotonic)
    passed. An rclpy participant is created only after this: Fast DDS and RustDDS participants
    started in the same instant now and then never exchange their endpoints."""
    while True:
        with open(log_path) as f:
            text = f.read()
        if after:
            text = text.split(f"--- launch: restart {after} ---", 1)[-1]
        if " up: " in text:
            return True
        if p.poll() is not None or time.monotonic() > deadline:
            return False
        time.sleep(0.01)


def stop(procs, grace=10.0):
    """SIGINT every live process, wait up to `grace` s, then SIGKILL; returns exit codes."""
    for p in procs.values():
        if p.poll() is None:
            p.send_signal(signal.SIGINT)
    deadline = time.monotonic() + grace
    codes = {}
    for name, p in procs.items():
        try:
            codes[name] = p.wait(timeout=max(0.1, deadline - time.monotonic()))
        except subprocess.TimeoutExpired:
            p.kill()
            codes[name] = f"killed after {grace:.0f} s"
    return codes


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", default=os.path.join(ROOT, "results", "ros"))
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--arm", default="ccs",
                    help="the brain's arm parameter: ccs, fcs or an ablation, as for cfcs train "
                         "(the brain checks it; the orchestrator reads it from the brain)")
    ap.add_argument("--config", default="", help="experiment TOML, as for cfcs train")
    ap.add_argument("--max-intervals", type=int, default=None)
    ap.add_argument("--namespace", default="")
    ap.add_argument("--bin-dir", default=os.path.join(ROOT, "target", "release"))
    ap.add_argument("--checkpoint-every", type=int, default=1,
                    help="episodes between brain checkpoints (0: none; 1: a crash loses at most the episode under way)")
    ap.add_argument("--checkpoint-sync", action="store_true",
                    help="flush each checkpoint to the disk (the brain's checkpoint_sync), so that it "
                         "survives a crash of the machine; without it a checkpoint survives a crash "
                         "of a node, which is what the supervisor's restarts resume from (a crash of "
                         "the machine ends this launcher's run anyway)")
    ap.add_argument("--executor", choices=["events", "single"], default="events",
                    help="the orchestrator's rclpy executor (orchestrator.py --executor)")
    ap.add_argument("--pin", nargs="?", const="auto", default="", metavar="SIM,BRAIN",
                    help="pin the simulator and the brain each to one CPU (their RustDDS threads "
                         "with them; the orchestrator stays free): `--pin` alone takes the first "
                         "two CPUs this launcher may run on, `--pin 2,3` those two. A step's "
                         "hand-offs between a node and its RustDDS thread then stay on one core: "
                         "some 10 %% more lock-step steps/s on a 2-core machine (README, Speed)")
    ap.add_argument("--network", action="store_true",
                    help="discover peers on all interfaces (default: this host only)")
    ap.add_argument("--no-figures", action="store_true")
    ap.add_argument("--no-supervise", action="store_true",
                    help="end the run when a node dies, instead of restarting the nodes")
    ap.add_argument("--max-restarts", type=int, default=5)
    ap.add_argument("--max-memory", type=int, default=2048, metavar="MB",
                    help="address-space limit of each node (0: none); a hostile datagram that "
                         "asks RustDDS for gigabytes then kills the node, which is restarted")
    ap.add_argument("--record", default="", metavar="FILE.mcap",
                    help="also record the run's topics into this MCAP file (cfcs_record)")
    a = ap.parse_args(argv)
    cpus = {}
    if a.pin:
        try:
            cpus = dict(zip(("khepera_sim", "cfcs_brain"), pin_cpus(a.pin, os.sched_getaffinity(0))))
        except ValueError as e:
            ap.error(str(e))
    # Stopped by SIGINT or SIGTERM, the launcher stops its nodes and the orchestrator first
    # (they run in their own sessions and would outlive it). SIGINT is reset because a
    # launcher started in the background of a script inherits it ignored.
    def interrupted(*_):
        raise KeyboardInterrupt
    signal.signal(signal.SIGINT, interrupted)
    signal.signal(signal.SIGTERM, interrupted)
    out = os.path.abspath(a.out)
    os.makedirs(os.path.join(out, "logs"), exist_ok=True)
    if not a.network:  # inherited by the nodes and the orchestrator
        os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    cfg = os.path.abspath(a.config) if a.config else ""
    ros = ["--ros-args"]
    if a.namespace:
        ros += ["-r", f"__ns:={a.namespace}"]
    ros_ns = list(ros)  # the recorder takes no config
    if cfg:
        ros += ["-p", f"config_file:={cfg}"]
    names = ("khepera_sim", "cfcs_brain", "cfcs") + (("cfcs_record",) if a.record else ())
    bins = {n: os.path.join(a.bin_dir, n) for n in names}
    # The orchestrator asks this `cfcs` for the resolved configuration and the criterion.
    os.environ["CFCS_BIN"] = bins["cfcs"]
    for n, b in bins.items():
        if not os.access(b, os.X_OK):
            print(f"launch: {b} not found: build with `cargo build --release -p cfcs-ros -p cfcs-cli`",
                  file=sys.stderr)
            return 2
    logs = {n: open(os.path.join(out, "logs", f"{n}.log"), "w") for n in names if n != "cfcs"}
    recorder = {}
    if a.record:
        # Up (its readers announced) before the nodes start, so that it hears the first step.
        recorder["cfcs_record"] = start([bins["cfcs_record"]] + ros_ns + [
            "-p", f"path:={os.path.abspath(a.record)}"], logs["cfcs_record"])
        if not wait_up(recorder["cfcs_record"], logs["cfcs_record"].name, time.monotonic() + 30.0):
            print(f"launch: cfcs_record did not come up; see {out}/logs/cfcs_record.log", file=sys.stderr)
            stop(recorder)
            return 1
    cmds = {
        # A recording holds every step's /clock, as `cfcs train --record` does.
        "khepera_sim": [bins["khepera_sim"]] + ros + (["-p", "clock_rate:=0.0"] if a.record else []),
        "cfcs_brain": [bins["cfcs_brain"]] + ros + [
            "-p", f"seed:={a.seed}", "-p", f"arm:={a.arm}",
            "-p", f"checkpoint_path:={os.path.join(out, 'checkpoint.json')}",
            "-p", f"checkpoint_every:={a.checkpoint_every}",
            "-p", f"checkpoint_sync:={'true' if a.checkpoint_sync else 'false'}"],
    }
    procs = {n: start(c, logs[n], a.max_memory, cpus.get(n)) for n, c in cmds.items()}
    if cpus:
        # What the kernel holds, not what was asked: a failed pin shows here.
        print("launch: pinned " + ", ".join(
            f"{n} to CPU {','.join(map(str, sorted(os.sched_getaffinity(p.pid))))}" for n, p in procs.items()),
            file=sys.stderr)
    orch_cmd = [sys.executable, os.path.join(HERE, "orchestrator.py"), "--seed", str(a.seed),
                "--out", out, "--namespace", a.namespace, "--executor", a.executor]
    if cfg:
        orch_cmd += ["--config", cfg]
    if a.max_intervals:
        orch_cmd += ["--max-intervals", str(a.max_intervals)]
    def first_late(procs, after=0):
        """The first node of `procs` not up within 30 s (after the `after`-th restart), or None."""
        deadline = time.monotonic() + 30.0
        return next((n for n, p in procs.items() if not wait_up(p, logs[n].name, deadline, after)), None)

    def end_orchestrator():
        orch.send_signal(signal.SIGINT)
        orch.wait(10)

    rc = 1
    late = first_late(procs)
    if late:
        print(f"launch: {late} did not come up; see {out}/logs/{late}.log", file=sys.stderr)
        stop(procs)
        stop(recorder)
        return 1
    orch = subprocess.Popen(orch_cmd, start_new_session=True)
    restarts = 0
    try:
        while orch.poll() is None:
            dead = {n: p.returncode for n, p in procs.items() if p.poll() is not None}
            if not dead:
                time.sleep(0.1)
                continue
            print(f"launch: {', '.join(f'{n} exited with {c}' for n, c in dead.items())}; "
                  f"see {out}/logs/", file=sys.stderr)
            if a.no_supervise or restarts >= a.max_restarts:
                end_orchestrator()
                break
            # The graph restarts as a whole: a new simulator, and a brain resumed from the
            # checkpoint of the last episode ended; the orchestrator runs the episode under way
            # again from its start, so no episode is learned twice and none is lost.
            restarts += 1
            stop(procs, grace=3.0)
            for n in procs:
                logs[n].write(f"\n--- launch: restart {restarts} ---\n")
                logs[n].flush()
            procs = {n: start(c + (["-p", "resume:=true"] if n == "cfcs_brain" else []), logs[n],
                              a.max_memory, cpus.get(n)) for n, c in cmds.items()}
            late = first_late(procs, after=restarts)
            if late:
                print(f"launch: {late} did not come up again", file=sys.stderr)
                end_orchestrator()
                break
            orch.send_signal(signal.SIGUSR1)
            print(f"launch: nodes restarted ({restarts}/{a.max_restarts})", file=sys.stderr)
        rc = orch.wait()
        if restarts and rc == 0:
            print(f"launch: the run went on through {restarts} restart(s)", file=sys.stderr)
    except KeyboardInterrupt:
        end_orchestrator()
        rc = 130
    finally:
        codes = stop(procs)
        # The recorder last, once nothing publishes: it has heard everything, then ends the file.
        time.sleep(0.5 if recorder else 0)
        codes.update(stop(recorder))
        for f in logs.values():
            f.close()
    bad = {n: c for n, c in codes.items() if c != 0}
    if bad:
        print(f"launch: nodes did not stop cleanly: {bad}", file=sys.stderr)
        rc = rc or 1
    if rc == 0 and not a.no_figures:
        cmd = [bins["cfcs"], "figures", "--run", out, "--seed", str(a.seed), "--arm", a.arm]
        if cfg:
            cmd += ["--config", cfg]
        rc = subprocess.call(cmd)
    return rc


if __name__ == "__main__":
    sys.exit(main())
