#!/usr/bin/env python3
"""Runs training episodes of the CFCS over ROS 2: for each episode, reset the simulator
(`reset_episode`), wait for the episode to end (`episode_status`), hand the episode's reward to
the brain (`cfcs/end_episode`). Hands each episode's raw record (its final status and the
brain's answer) to Rust (`cfcs run-files`), which writes the same `episodes.csv` and
`intervals.csv` as the in-process `cfcs train` and the run's summary, and decides as it does
when the run stops: once the paper's terminal criterion has held and the primary measure's
episodes are trained, or at the interval cap.

Python stays off the per-step path: the simulator and the brain talk to each other directly;
this script acts once per episode.
"""

import argparse
import json
import os
import subprocess
import sys
import time

import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from cfcs_msgs.msg import EpisodeStatus
from rcl_interfaces.msg import ParameterType
from rcl_interfaces.srv import GetParameters
from cfcs_msgs.srv import EndEpisode, ResetEpisode, StateFile

# Seconds before a reset_episode request is sent again: longer than the 5 s a node's service
# may wait until the client can hear its reply (cfcs_ros::shell::REPLY_WAIT), so that a slow
# discovery is not taken for a lost request (a retry repeats the episode's status message).
RESET_TIMEOUT = 6.0
# The same once the nodes were restarted during the episode, where a request sent before the
# new simulator matched it is lost outright and a quick retry gets the run going again sooner.
RESET_TIMEOUT_AFTER_RESTART = 2.0

class NodeMissing(RuntimeError):
    """A node of the graph did not answer in time."""


def cfcs_bin():
    """The `cfcs` command: $CFCS_BIN, else the release build of this checkout, else the debug one."""
    if os.environ.get("CFCS_BIN"):
        return os.environ["CFCS_BIN"]
    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    for profile in ("release", "debug"):
        path = os.path.join(root, "target", profile, "cfcs")
        if os.path.exists(path):
            return path
    raise FileNotFoundError("cfcs not built: cargo build --release -p cfcs-cli (or set CFCS_BIN)")


def cfcs(*args):
    """Runs `cfcs ARGS`; returns its standard output."""
    r = subprocess.run([cfcs_bin(), *args], capture_output=True, text=True)
    if r.returncode != 0:
        raise RuntimeError(f"cfcs {' '.join(args)}: {r.stderr.strip()}")
    return r.stdout


def load_config(path):
    """The resolved experiment configuration of `cfcs train --config PATH` (defaults when
    empty), as Rust resolves it (`cfcs config`): no default is repeated here."""
    return json.loads(cfcs("config", *(["--config", path] if path else [])))


def run_files(cfg_path, records, out, cap, meta=None):
    """Rust writes the run's files from the raw episode records (`cfcs run-files`):
    episodes.csv and intervals.csv as `cfcs train` writes them, and with `meta` summary.json
    and summary.md; returns what it prints: the successes per complete interval, the
    criterion interval, whether the run is done (`ExperimentConfig::training_done`), the
    episodes and steps, and the last interval's row. No format or aggregation is repeated
    here."""
    args = ["run-files", "--config", cfg_path, "--records", records, "--out", out,
            "--max-intervals", str(cap)]
    if meta is not None:
        args += ["--meta", json.dumps(meta)]
    return json.loads(cfcs(*args))


class Orchestrator:
    """The episode loop against a simulator and a brain in namespace `ns`."""

    def __init__(self, node, ns="", call_timeout=10.0, executor=None):
        self.node = node
        # When the graph first answered a reset (the end of start-up: the simulator replies
        # only once it can be heard, which on a slow discovery takes seconds); None before.
        self.first_answer = None
        # A node belongs to one executor: reuse the caller's if it has one.
        self.executor = executor or SingleThreadedExecutor(context=node.context)
        if executor is None:
            self.executor.add_node(node)
        p = (ns.rstrip("/") + "/") if ns else ""
        self.prefix = p
        self.reset = node.create_client(ResetEpisode, p + "reset_episode")
        self.end = node.create_client(EndEpisode, p + "cfcs/end_episode")
        self.save = node.create_client(StateFile, p + "cfcs/save_state")
        qos = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.VOLATILE, history=HistoryPolicy.KEEP_LAST)
        self.finals = {}
        # Seconds spent between episodes: from each final status's arrival to the next reset's
        # answer (the episode's end and the next one's reset), and when the last one arrived.
        self.between = 0.0
        self.final_at = None
        node.create_subscription(EpisodeStatus, p + "episode_status", self._status, qos)
        self.call_timeout = call_timeout
        # Set (by SIGUSR1 from a supervising launcher) when the nodes were restarted: the
        # episode under way is run again from its start, by a brain resumed from the checkpoint
        # of the last episode ended (so no episode is learned twice, and none lost).
        self.restarted = False

    def nodes_restarted(self, *_):
        """Signal handler: the supervisor restarted the nodes."""
        self.restarted = True

    def _status(self, m):
        if m.outcome != EpisodeStatus.RUNNING:
            self.finals[m.episode] = (m, time.monotonic())

    def spin_until(self, cond, timeout):
        """Spins until `cond()` holds or `timeout` seconds pass; returns cond()."""
        deadline = time.monotonic() + timeout
        while not cond():
            left = deadline - time.monotonic()
            if left <= 0:
                return cond()
            self.executor.spin_once(timeout_sec=min(0.1, left))
        return True

    def wait_for_nodes(self, timeout=30.0):
        """Waits for both services (retrying), raising NodeMissing with the missing node named."""
        deadline = time.monotonic() + timeout
        for client, who in ((self.reset, "khepera_sim (reset_episode)"),
                            (self.end, "cfcs_brain (cfcs/end_episode)")):
            while not client.wait_for_service(timeout_sec=0.5):
                self.executor.spin_once(timeout_sec=0.0)
                if time.monotonic() > deadline:
                    raise NodeMissing(f"{who} not found after {timeout:.0f} s: is the node running "
                                      f"in this ROS_DOMAIN_ID ({os.environ.get('ROS_DOMAIN_ID', '0')})?")

    def call(self, client, req, what, retries=0, timeout=None, after_restart=None):
        """Sends `req` and waits for the answer, up to `timeout` per attempt; a restart of the
        nodes during the wait sends it again at once, then waits `after_restart` (when given)
        per attempt, as a request sent before the new node matched it is lost."""
        timeout = timeout or self.call_timeout
        for attempt in range(retries + 1):
            # A restarted node is a new server: wait until it is matched before sending.
            if not self.spin_until(lambda: client.service_is_ready(), timeout):
                continue
            fut = client.call_async(req)
            # A restart during the wait (SIGUSR1) loses the request: send it again at once.
            restarted = self.restarted
            self.spin_until(lambda: fut.done() or self.restarted != restarted, timeout)
            if fut.done():
                return fut.result()
            client.remove_pending_request(fut)
            if self.restarted != restarted:
                timeout = after_restart or timeout
                continue
            self.node.get_logger().warn(f"{what}: no answer in {timeout} s "
                                        f"(attempt {attempt + 1}/{retries + 1})")
        raise NodeMissing(f"{what}: no answer after {retries + 1} attempts")

    def brain_arm(self, brain="cfcs_brain"):
        """The brain's `arm` parameter (ccs, fcs or an ablation): the one source of the arm a
        run trains, read over the brain's parameter service."""
        client = self.node.create_client(GetParameters, self.prefix + brain + "/get_parameters")
        try:
            r = self.call(client, GetParameters.Request(names=["arm"]), f"{brain}/get_parameters",
                          retries=2)
        finally:
            self.node.destroy_client(client)
        if len(r.values) != 1 or r.values[0].type != ParameterType.PARAMETER_STRING:
            raise NodeMissing(f"{brain} has no arm parameter: is it an older cfcs_brain?")
        return r.values[0].string_value

    def save_state(self, path):
        """Asks the brain to save its learner state to `path` (absolute)."""
        r = self.call(self.save, StateFile.Request(path=path), "cfcs/save_state")
        if not r.success:
            raise RuntimeError(f"cfcs/save_state refused: {r.message}")
        return r.path

    def episode(self, run_seed, episode, episode_timeout, max_reruns=5):
        """Runs one episode; returns (final EpisodeStatus, EndEpisode response). If the nodes
        are restarted before it ends, or the brain that ends it did not live it (it was resumed
        from its checkpoint after the simulator ended the episode), it is run again from its
        start, at most `max_reruns` times."""
        for run in range(max_reruns + 1):
            self.restarted = False
            self.finals.pop(episode, None)
            # The simulator answers a retry from this client without restarting the episode
            # (and publishes the episode's status again). It may hold its reply up to 5 s until
            # it can be heard (cfcs_ros::shell::REPLY_WAIT), so a retry comes only after that.
            r = self.call(self.reset, ResetEpisode.Request(run_seed=run_seed, episode=episode),
                          "reset_episode", retries=10,
                          timeout=min(RESET_TIMEOUT_AFTER_RESTART if run else RESET_TIMEOUT,
                                      self.call_timeout),
                          after_restart=RESET_TIMEOUT_AFTER_RESTART)
            if not r.success:
                raise RuntimeError(f"reset_episode refused: {r.message}")
            answered = time.monotonic()
            if self.first_answer is None:
                self.first_answer = answered
            if self.final_at is not None:
                self.between += answered - self.final_at
                self.final_at = None
            ended = lambda: episode in self.finals or self.restarted
            if not self.spin_until(ended, episode_timeout):
                raise NodeMissing(f"episode {episode} did not end within {episode_timeout:.0f} s: "
                                  "is cfcs_brain answering the simulator's perceptions?")
            if self.restarted:
                self.node.get_logger().warn(f"nodes restarted during episode {episode}: running it again")
                continue
            st, self.final_at = self.finals.pop(episode)
            # Numbered, so the brain answers a retry from cache instead of learning twice.
            e = self.call(self.end, EndEpisode.Request(episode=episode, reward=st.reward),
                          "cfcs/end_episode", retries=2)
            if not e.success and e.message.startswith("not lived:"):
                self.node.get_logger().warn(f"episode {episode}: {e.message}")
                # The simulator takes a repeated reset from the same client for a retry of the
                # episode under way; a new client's reset starts the episode again.
                self.node.destroy_client(self.reset)
                self.reset = self.node.create_client(ResetEpisode, self.prefix + "reset_episode")
                continue
            if not e.success:
                raise RuntimeError(f"cfcs/end_episode refused: {e.message}")
            return st, e
        raise RuntimeError(f"episode {episode} was run {max_reruns + 1} times without ending")


def train(orch, cfg, seed, arm, out, max_intervals=None, progress=True):
    """The training loop of `cfcs train` over ROS 2: each episode's final status and the
    brain's answer to its end go, raw, to `records.jsonl` in `out`; Rust (`cfcs run-files`)
    makes the CSVs, the criterion, the stopping rule and the summaries from them."""
    os.makedirs(out, exist_ok=True)
    n = cfg["interval_episodes"]
    cap = max_intervals or cfg["max_intervals"]
    episode_timeout = 30.0 + 0.5 * cfg["sim"]["episode"]["max_steps"]
    cfg_path = os.path.join(out, "config.json")
    with open(cfg_path, "w") as f:
        json.dump(cfg, f)
    records = os.path.join(out, "records.jsonl")
    t0 = time.monotonic()
    between0, orch.final_at = orch.between, None
    interrupted = False
    with open(records, "w") as rec:
        try:  # Ctrl-C: the episodes and intervals done so far are written all the same
            for interval in range(1, cap + 1):
                for k in range(n):
                    ep = (interval - 1) * n + k + 1
                    st, e = orch.episode(seed, ep, episode_timeout)
                    rec.write(json.dumps({
                        "episode": ep, "outcome": st.outcome, "steps": st.steps,
                        "reward": float(st.reward), "collisions": st.collisions,
                        "distinct_rules": e.distinct_rules, "biased_decisions": e.biased_decisions,
                        "covered_decisions": e.covered_decisions, "replacements": e.replacements,
                        "covers": e.covers, "mean_strength": float(e.mean_strength)}) + "\n")
                    rec.flush()
                p = run_files(cfg_path, records, out, cap)
                if progress:
                    el = time.monotonic() - (orch.first_answer or t0)
                    last = p["last"]
                    print(f"interval {interval}/{cap}: {last['successes']}/{n} successes, "
                          f"{last['mean_steps']:.0f} steps per episode, {p['steps'] / el:.0f} steps/s",
                          flush=True)
                if p["done"]:
                    break
        except KeyboardInterrupt:
            interrupted = True
    # The run's time counts from the graph's first answer, as a ping-pong's from its handshake;
    # the start-up before it is reported apart.
    started = orch.first_answer or t0
    now = time.monotonic()
    # The last episode's end counts as time between episodes too.
    between = orch.between - between0 + (now - orch.final_at if orch.final_at is not None else 0.0)
    meta = {"arm": arm, "seed": seed, "transport": "ros2",
            "domain_id": int(os.environ.get("ROS_DOMAIN_ID", "0") or 0),
            "seconds": now - started, "startup_seconds": started - t0,
            "between_episodes_seconds": between, "interrupted": interrupted}
    run_files(cfg_path, records, out, cap, meta)
    with open(os.path.join(out, "summary.json")) as f:
        return json.load(f)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--arm", default=None,
                    help="the arm expected (the brain's arm parameter decides; by default it is "
                         "read from the brain, and a brain of another arm is an error)")
    ap.add_argument("--brain-node", default="cfcs_brain",
                    help="the brain's node name (under --namespace), whose arm is read")
    ap.add_argument("--config", default="", help="experiment TOML, as for cfcs train")
    ap.add_argument("--out", default="results/ros")
    ap.add_argument("--namespace", default="", help="namespace of the sim and brain")
    ap.add_argument("--max-intervals", type=int, default=None)
    ap.add_argument("--wait", type=float, default=30.0, help="seconds to wait for the nodes")
    ap.add_argument("--executor", choices=["events", "single"], default="events",
                    help="rclpy executor: events (rclpy.experimental.EventsExecutor, about half "
                         "the CPU an episode of single and some 7 %% more lock-step steps/s here) "
                         "or single (SingleThreadedExecutor)")
    ap.add_argument("--save-state", default="learner_state.json",
                    help="file (in --out unless absolute) the brain saves its state to at the end; "
                         "empty: none")
    a = ap.parse_args(argv)
    cfg = load_config(a.config)
    rclpy.init()
    # It has no parameters to serve: their six services would only lengthen every wait.
    node = Node("cfcs_orchestrator", start_parameter_services=False)
    try:
        executor = None
        if a.executor == "events":
            from rclpy.experimental import EventsExecutor
            executor = EventsExecutor(context=node.context)
            executor.add_node(node)
        orch = Orchestrator(node, a.namespace, executor=executor)
        import signal
        signal.signal(signal.SIGUSR1, orch.nodes_restarted)
        orch.wait_for_nodes(a.wait)
        arm = orch.brain_arm(a.brain_node)
        if a.arm not in (None, arm):
            print(f"orchestrator: --arm {a.arm}, but the brain's arm is {arm}", file=sys.stderr)
            return 2
        a.arm = arm
        s = train(orch, cfg, a.seed, a.arm, a.out, a.max_intervals)
        if s["run"]["interrupted"]:
            print(f"orchestrator: interrupted after {s['run']['episodes']} episodes; "
                  f"the results so far are in {a.out}", file=sys.stderr)
            return 130
        if a.save_state:
            orch.save_state(os.path.abspath(os.path.join(a.out, a.save_state)))
        c = s["run"]["criterion_interval"]
        print(f"{a.arm} seed {a.seed} over ROS 2: criterion "
              f"{'held at interval %d' % c if c else 'not reached'}; results in {a.out}")
        return 0
    except NodeMissing as e:
        print(f"orchestrator: {e}", file=sys.stderr)
        return 3
    except KeyboardInterrupt:
        print("orchestrator: interrupted", file=sys.stderr)
        return 130
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


if __name__ == "__main__":
    sys.exit(main())
