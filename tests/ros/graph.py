"""Helpers of the ROS 2 integration tests: start the Rust nodes as separate processes in their
own ROS domain (localhost-only discovery; the test runner adds a private network namespace
when it can), talk to them from rclpy in a private rclpy context, stop them cleanly."""

import json
import os
import signal
import subprocess
import sys
import time

import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
BIN = os.environ.get("CFCS_BIN_DIR", os.path.join(ROOT, "target", "debug"))
# The orchestrator asks this `cfcs` for the resolved configuration and the criterion.
os.environ.setdefault("CFCS_BIN", os.path.join(BIN, "cfcs"))
sys.path.insert(0, ROOT)

from sim_py import cfcs_launch  # noqa: E402  (for the nodes' start-up wait)

_next_domain = [int(os.environ.get("CFCS_TEST_DOMAIN_BASE", "40"))]


def fresh_domain():
    """A domain id no other graph of this test run uses."""
    _next_domain[0] += 1
    return _next_domain[0]


def node_env(domain):
    env = dict(os.environ)
    env["ROS_DOMAIN_ID"] = str(domain)
    env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    env.pop("ROS_LOCALHOST_ONLY", None)
    return env


# A short run: two intervals of four episodes of at most 40 steps.
TINY = "interval_episodes = 4\nmax_intervals = 2\n[sim.episode]\nmax_steps = 40\n"
# A small run in which episodes succeed (seed 3: two successes in interval 2) and the rule GA
# runs (27 times), so that comparing runs over DDS and in process compares learning.
LEARNING = ("interval_episodes = 6\nmax_intervals = 2\nfrozen_episodes = 0\n[sim.episode]\nmax_steps = 100\n"
            "success_radius = 0.35\n[learner.rule_ga]\ninterval = 40\n")


def write_config(tmp, text=TINY):
    """An experiment TOML in `tmp`; returns its path."""
    path = os.path.join(tmp, "tiny.toml")
    with open(path, "w") as f:
        f.write(text)
    return path


def in_process_files(config, seed, out):
    """`cfcs train` of (config, seed) into `out`; returns its episodes.csv and intervals.csv."""
    subprocess.run([os.path.join(BIN, "cfcs"), "train", "--config", config, "--seed", str(seed),
                    "--out", out], check=True, capture_output=True)
    return read_run(out)


def learner_state(path):
    """A saved learner state (rules with strengths and activations, SLGA, RNG streams, counters)."""
    with open(path) as f:
        return json.load(f)


def read_run(out):
    """The episodes.csv and intervals.csv of a run directory."""
    files = {}
    for f in ("episodes.csv", "intervals.csv"):
        with open(os.path.join(out, f)) as h:
            files[f] = h.read()
    return files


class Proc:
    """A node process with its log."""

    def __init__(self, name, args, domain, log_dir, max_memory_mb=0):
        """With `max_memory_mb`, under that address-space limit, as `cfcs_launch.py` runs nodes."""
        self.name = name
        self.log_path = os.path.join(log_dir, f"{name}-{domain}-{time.monotonic_ns()}.log")
        self.log = open(self.log_path, "w")

        def limit():
            if max_memory_mb:
                import resource
                resource.setrlimit(resource.RLIMIT_AS, (max_memory_mb << 20, max_memory_mb << 20))
        self.p = subprocess.Popen([os.path.join(BIN, name)] + args, env=node_env(domain),
                                  stdout=self.log, stderr=subprocess.STDOUT, preexec_fn=limit)

    def stop(self, sig=signal.SIGINT, timeout=10.0):
        """Sends `sig`, returns (exit code, seconds to exit)."""
        t0 = time.monotonic()
        if self.p.poll() is None:
            self.p.send_signal(sig)
        try:
            rc = self.p.wait(timeout)
        except subprocess.TimeoutExpired:
            self.p.kill()
            rc = "timeout"
        self.log.close()
        return rc, time.monotonic() - t0

    def wait_up(self, timeout=30.0):
        """Waits for the node's "up:" log line (its endpoints exist); raises with the log tail
        if it exits or is not up in `timeout` s."""
        if not cfcs_launch.wait_up(self.p, self.log_path, time.monotonic() + timeout):
            raise RuntimeError(f"{self.name} not up (exit {self.p.poll()}):\n{self.tail()}")

    def tail(self, n=20):
        with open(self.log_path) as f:
            return "".join(f.readlines()[-n:])


def up(*procs):
    """Waits until every node in `procs` is up; a graph's rclpy participant is created only
    after this, for the reason `cfcs_launch.wait_up` gives (5 graphs in 620 here never matched
    when created together; none in 285 created in order)."""
    for p in procs:
        p.wait_up()


class Client:
    """rclpy in its own context on `domain`."""

    def __init__(self, domain, name="cfcs_test"):
        os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
        self.ctx = rclpy.Context()
        rclpy.init(context=self.ctx, domain_id=domain)
        self.node = Node(name, context=self.ctx)
        self.executor = SingleThreadedExecutor(context=self.ctx)
        self.executor.add_node(self.node)

    def spin_until(self, cond, timeout):
        deadline = time.monotonic() + timeout
        while not cond():
            if time.monotonic() > deadline:
                return cond()
            self.executor.spin_once(timeout_sec=0.05)
        return True

    def call(self, client, req, timeout=20.0):
        if not client.wait_for_service(timeout_sec=timeout):
            raise TimeoutError(f"service {client.srv_name} not available")
        fut = client.call_async(req)
        if not self.spin_until(fut.done, timeout):
            raise TimeoutError(f"service {client.srv_name} did not answer")
        return fut.result()

    def close(self):
        self.node.destroy_node()
        self.executor.shutdown()
        rclpy.shutdown(context=self.ctx)

