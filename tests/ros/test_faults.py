"""Faults: hostile messages at both nodes, invalid parameters, a brain SIGKILLed and restarted
mid-run (resuming from its checkpoint while the orchestrator carries on), checkpoints killed
mid-write, and four graphs at once without cross-talk. Each test prints what it measured."""

import json
import math
import os
import random
import signal
import subprocess
import sys
import tempfile
import time
import unittest

from graph import (ROOT, Client, Proc, fresh_domain, in_process_files, learner_state, node_env, read_run, up,
                   write_config)

from sim_py import orchestrator
from cfcs_msgs.msg import EpisodeStatus
from cfcs_msgs.srv import StateFile
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import Twist
from nav_msgs.msg import Odometry
from rcl_interfaces.msg import Parameter, ParameterType, ParameterValue
from rcl_interfaces.srv import SetParameters
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import Image, Range

QOS = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.VOLATILE)


MARK = 7.0  # linear.y of the tests' own hostile twists


def finite_twist(t):
    return all(math.isfinite(v) for v in (t.linear.x, t.linear.y, t.linear.z, t.angular.x, t.angular.y, t.angular.z))


def diag_values(diags, name):
    for d in reversed(diags):
        for s in d.status:
            if s.name.endswith(name):
                return {k.key: k.value for k in s.values}
    return {}


def tiny_graph(prefix, max_memory_mb=0):
    """Both nodes on a fresh domain with the TINY config and /diagnostics every 0.2 s, up, and a
    client: (domain, config path, temporary directory, sim, brain, client)."""
    d, tmp = fresh_domain(), tempfile.mkdtemp(prefix=prefix)
    cfg = write_config(tmp)
    common = ["--ros-args", "-p", f"config_file:={cfg}", "-p", "diagnostics_period:=0.2"]
    sim, brain = (Proc(n, common, d, tmp, max_memory_mb) for n in ("khepera_sim", "cfcs_brain"))
    up(sim, brain)
    return d, cfg, tmp, sim, brain, Client(d)


class HostileInputTest(unittest.TestCase):
    def test_nodes_survive_hostile_messages(self):
        _, cfg, tmp, sim, brain, c = tiny_graph("cfcs-ros-test-")
        try:
            n = c.node
            cmds, odoms, diags = [], [], []
            n.create_subscription(Twist, "/cmd_vel", cmds.append, QOS)
            n.create_subscription(Odometry, "/odom", odoms.append, QOS)
            n.create_subscription(DiagnosticArray, "/diagnostics", diags.append, QOS)
            ir = n.create_publisher(Range, "/ir1", QOS)
            cam = n.create_publisher(Image, "/camera/image_raw", QOS)
            cmd = n.create_publisher(Twist, "/cmd_vel", QOS)
            sent = {"ranges": 0, "images": 0, "twists": 0}
            bad_ranges = [float("nan"), -1.0, float("-inf")]
            bad_images = [Image(width=80, height=60, step=240, encoding="rgb8", data=bytes(100)),  # truncated
                          Image(width=80, height=60, step=100, encoding="rgb8", data=bytes(14400)),  # step
                          Image(width=80, height=60, step=240, encoding="yuv422", data=bytes(14400)),
                          Image(width=0, height=0, step=0, encoding="rgb8")]
            bad_twists = [(float("nan"), 0.0), (0.0, float("inf")), (1e300, -1e300)]

            def hostile():
                i = sent["ranges"]
                ir.publish(Range(max_range=0.05, range=bad_ranges[i % 3]))
                cam.publish(bad_images[i % 4])
                t = Twist()
                t.linear.x, t.angular.z = bad_twists[i % 3]
                t.linear.y = MARK  # ours: the brain never sets linear.y (the sim ignores it)
                cmd.publish(t)
                for k in sent:
                    sent[k] += 1
            n.create_timer(0.05, hostile)
            orch = orchestrator.Orchestrator(n, executor=c.executor)
            orch.wait_for_nodes(20)
            s = orchestrator.train(orch, orchestrator.load_config(cfg), 1, "ccs", os.path.join(tmp, "out"), progress=False)
            c.spin_until(lambda: False, 0.6)
            self.assertEqual(s["run"]["episodes"], 8, "the episode loop went on")
            self.assertIsNone(brain.p.poll(), "brain alive")
            self.assertIsNone(sim.p.poll(), "sim alive")
            # The brain's commands are every twist without the mark, finite or not.
            brain_twists = [t for t in cmds if t.linear.y != MARK]
            self.assertGreater(len(brain_twists), 100)
            self.assertEqual([t for t in brain_twists if not finite_twist(t)], [],
                             "the brain published a non-finite command")
            self.assertGreater(len(cmds) - len(brain_twists), 0, "the hostile twists were heard")
            self.assertTrue(all(math.isfinite(o.pose.pose.position.x) and math.isfinite(o.pose.pose.position.y)
                                and 0 <= o.pose.pose.position.x <= 1 and 0 <= o.pose.pose.position.y <= 1 for o in odoms))
            b, sv = diag_values(diags, "brain"), diag_values(diags, "simulator")
            for key in ("rejected_range_nan", "rejected_range_below_min", "rejected_image_layout", "rejected_image_encoding"):
                self.assertGreater(int(b.get(key, "0")), 0, f"{key}: {b}")
            self.assertGreater(int(sv.get("rejected_commands", "0")), 0, sv)
            # In lock-step, the hostile publisher's twists never stepped the world.
            self.assertGreater(int(sv.get("foreign_commands", "0")), 0, sv)
            print(f"\n  hostile: sent {sent}; brain refused {b['rejected_inputs']} "
                  f"({ {k[9:]: v for k, v in b.items() if k.startswith('rejected_') and k != 'rejected_inputs'} }), "
                  f"sim refused {sv['rejected_commands']} twists and ignored {sv['foreign_commands']} foreign ones; "
                  f"both alive, all odometry finite and in the arena")
            # Invalid parameter values are refused with a reason and the old value kept.
            setp = n.create_client(SetParameters, "/khepera_sim/set_parameters")
            v = lambda x: Parameter(name="cmd_timeout", value=ParameterValue(type=ParameterType.PARAMETER_DOUBLE, double_value=x))
            r = c.call(setp, SetParameters.Request(parameters=[v(-1.0), v(float("nan")), v(0.3)]))
            self.assertFalse(r.results[0].successful)
            self.assertIn("must be > 0", r.results[0].reason)
            self.assertFalse(r.results[1].successful)
            self.assertIn("not finite", r.results[1].reason)
            self.assertTrue(r.results[2].successful, r.results[2].reason)
        finally:
            self.assertEqual(sim.stop()[0], 0)
            self.assertEqual(brain.stop()[0], 0)
            c.close()


class BrainRestartTest(unittest.TestCase):
    def test_sigkilled_brain_resumes_from_its_checkpoint(self):
        d, tmp = fresh_domain(), tempfile.mkdtemp(prefix="cfcs-ros-test-")
        cfg = write_config(tmp, "interval_episodes = 5\nmax_intervals = 2\n[sim.episode]\nmax_steps = 40\n")
        ckpt = os.path.join(tmp, "checkpoint.json")
        # checkpoint_every at its default: every episode.
        bargs = ["--ros-args", "-p", f"config_file:={cfg}", "-p", f"checkpoint_path:={ckpt}",
                 "-p", "resume:=true"]
        sim = Proc("khepera_sim", ["--ros-args", "-p", f"config_file:={cfg}"], d, tmp)
        procs = {"brain": Proc("cfcs_brain", bargs, d, tmp)}
        up(sim, procs["brain"])
        c = Client(d)
        killed = {}

        def on_status(m):
            # Kill the brain in the middle of episode 6 (checkpoint after episode 5).
            if m.episode == 6 and m.outcome == EpisodeStatus.RUNNING and not killed:
                killed["at"] = time.monotonic()
                procs["brain"].stop(signal.SIGKILL)
                procs["brain"] = Proc("cfcs_brain", bargs, d, tmp)
        try:
            c.node.create_subscription(EpisodeStatus, "/episode_status", on_status, QOS)
            orch = orchestrator.Orchestrator(c.node, executor=c.executor)
            orch.wait_for_nodes(20)

            t0 = time.monotonic()
            s = orchestrator.train(orch, orchestrator.load_config(cfg), 2, "ccs", os.path.join(tmp, "out"), progress=False)
            self.assertIn("at", killed, "the brain was never killed")
            self.assertEqual(s["run"]["episodes"], 10, "the orchestrator carried on to the end")
            # The brain's own count of episodes learned.
            r = c.call(c.node.create_client(StateFile, "/cfcs/save_state"), StateFile.Request(path=os.path.join(tmp, "final.json")))
            self.assertTrue(r.success, r.message)
            with open(os.path.join(tmp, "final.json")) as f:
                learned = json.load(f)["counters"]["episodes"]
            lost = s["run"]["episodes"] - learned
            print(f"\n  restart: brain SIGKILLed in episode 6, restarted from the checkpoint of episode 5; "
                  f"run finished {s['run']['episodes']} episodes in {time.monotonic() - t0:.1f} s, "
                  f"brain learned {learned}: {lost} episodes of learning lost")
            # At most the episode in progress: here the restarted brain answers the rest of
            # episode 6 and ends it, so only its first decisions' credit is gone.
            self.assertLessEqual(lost, 1, "more than the episode in progress was lost")
            self.assertIn("resumed from checkpoint", open(procs["brain"].log_path).read())
        finally:
            sim.stop()
            procs["brain"].stop()
            c.close()


class EndRaceTest(unittest.TestCase):
    def test_a_brain_killed_between_the_sims_end_and_its_own_is_run_again(self):
        """The brain is SIGKILLed after the simulator ended episode 6 and before the orchestrator
        asks the brain to end it (a hook on the orchestrator's call). The restarted brain,
        resumed from the checkpoint of episode 5, did not live episode 6 and refuses to end it
        ("not lived"); the orchestrator runs it again, so the run equals the in-process one.
        Before the fix the new brain ended episode 6 without a decision."""
        d, tmp = fresh_domain(), tempfile.mkdtemp(prefix="cfcs-ros-test-")
        cfg = write_config(tmp, "interval_episodes = 5\nmax_intervals = 2\nfrozen_episodes = 0\n"
                                "[sim.episode]\nmax_steps = 40\n")
        ckpt = os.path.join(tmp, "checkpoint.json")
        bargs = ["--ros-args", "-p", f"config_file:={cfg}", "-p", "seed:=2", "-p", f"checkpoint_path:={ckpt}",
                 "-p", "resume:=true"]
        sim = Proc("khepera_sim", ["--ros-args", "-p", f"config_file:={cfg}"], d, tmp)
        procs = {"brain": Proc("cfcs_brain", bargs, d, tmp)}
        up(sim, procs["brain"])
        c = Client(d)
        killed = []
        try:
            orch = orchestrator.Orchestrator(c.node, executor=c.executor)
            orch.wait_for_nodes(20)
            call = orch.call

            def hooked(client, req, what, **kw):
                if what == "cfcs/end_episode" and req.episode == 6 and not killed:
                    killed.append(procs["brain"].log_path)
                    procs["brain"].stop(signal.SIGKILL)
                    procs["brain"] = Proc("cfcs_brain", bargs, d, tmp)
                    up(procs["brain"])
                return call(client, req, what, **kw)
            orch.call = hooked
            out = os.path.join(tmp, "out")
            s = orchestrator.train(orch, orchestrator.load_config(cfg), 2, "ccs", out, progress=False)
            self.assertTrue(killed, "the brain was never killed")
            self.assertEqual(s["run"]["episodes"], 10)
            ref = in_process_files(cfg, 2, os.path.join(tmp, "inproc"))
            self.assertEqual(read_run(out), ref, "the run differs from the in-process one")
            with open(procs["brain"].log_path) as f:
                log = f.read()
            self.assertIn("resumed from checkpoint", log)
            self.assertIn("the checkpoint holds episode 5 ended", log)
            self.assertIn("not lived", log)
            print("\n  end race: brain SIGKILLed between the simulator's end of episode 6 and its own; "
                  "the new brain refused it, the orchestrator ran it again, the run equals the in-process one")
        finally:
            sim.stop()
            procs["brain"].stop()
            c.close()


class OrchestratorRetryTest(unittest.TestCase):
    def test_a_lost_reply_is_retried_and_answered_once(self):
        """The orchestrator's retry loop against a server whose first reply is lost: the server
        sleeps through the first attempt (its executor starts after the call timeout) and then
        answers both requests; the client has dropped the first, so the retry's answer is the
        one returned. (The brain answers a numbered retry from its cache, learning once: brain
        unit test a_repeated_episode_end_learns_once.)"""
        import threading
        import rclpy
        from rclpy.executors import SingleThreadedExecutor
        from cfcs_msgs.srv import EndEpisode
        c = Client(fresh_domain())
        server = rclpy.create_node("fake_brain", context=c.node.context)
        ex = SingleThreadedExecutor(context=c.node.context)
        ex.add_node(server)
        seen, stop = [], threading.Event()

        def serve(req, resp):
            seen.append(req.episode)
            resp.success, resp.episodes = True, 40 + len(seen)
            return resp
        server.create_service(EndEpisode, "/cfcs/end_episode", serve)
        spinner = threading.Thread(target=lambda: [ex.spin_once(timeout_sec=0.05) for _ in iter(stop.is_set, True)])
        try:
            orch = orchestrator.Orchestrator(c.node, call_timeout=1.0, executor=c.executor)
            threading.Timer(1.3, spinner.start).start()
            t0 = time.monotonic()
            r = orch.call(orch.end, EndEpisode.Request(episode=7, reward=1.0), "cfcs/end_episode", retries=2)
            took = time.monotonic() - t0
            self.assertEqual(seen, [7, 7], "sent once, then once again")
            self.assertTrue(r.success)
            self.assertEqual(r.episodes, 42, "the retry's answer, not the lost one's")
            self.assertGreaterEqual(took, 1.0, "the retry came after the call timeout")
            print(f"\n  retry: the first reply lost, the retry answered after {took:.2f} s")
        finally:
            stop.set()
            if spinner.is_alive():
                spinner.join(5)
            ex.shutdown()
            server.destroy_node()
            c.close()


DATAGRAM = bytes.fromhex(
    "525450530203010f010fdeadbeef0000000000021601200000001c00000100c7000100c200000000070000000100000001000004f0ffffff")


def file_text(f):
    """A file's text, empty while it does not exist."""
    if not os.path.exists(f):
        return ""
    with open(f) as h:
        return h.read()


class SupervisedRun:
    """`cfcs_launch.py` (supervising, seed 3, 20 short episodes) on a fresh domain, its nodes up, and
    a client recording `/episode_status` as (monotonic time, episode, outcome) in `seen`. A
    context manager: the run is interrupted and the client closed on the way out."""

    CONFIG = ("interval_episodes = 10\nmax_intervals = 2\nfrozen_episodes = 0\n"
              "[sim.episode]\nmax_steps = 100\nsuccess_radius = 0.35\n"
              "[learner.rule_ga]\ninterval = 40\n")

    def __init__(self, test, prefix, *launch_args):
        from graph import BIN
        self.test = test
        self.d, self.tmp = fresh_domain(), tempfile.mkdtemp(prefix=prefix)
        self.cfg = write_config(self.tmp, self.CONFIG)
        self.out = os.path.join(self.tmp, "ros")
        self.logs = {n: os.path.join(self.out, "logs", f"{n}.log") for n in ("khepera_sim", "cfcs_brain")}
        self.run = subprocess.Popen([sys.executable, os.path.join(ROOT, "sim_py", "cfcs_launch.py"), "--bin-dir", BIN,
                                     "--config", self.cfg, "--seed", "3", "--out", self.out, "--no-figures",
                                     *launch_args], env=node_env(self.d),
                                    stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        self.c = None
        self.seen = []

    def __enter__(self):
        deadline = time.monotonic() + 30
        while not all(" up: " in file_text(f) for f in self.logs.values()):
            self.test.assertLess(time.monotonic(), deadline, "nodes not up")
            time.sleep(0.05)
        self.c = Client(self.d)
        self.c.node.create_subscription(EpisodeStatus, "/episode_status",
                                        lambda m: self.seen.append((time.monotonic(), m.episode, m.outcome)), QOS)
        return self

    def __exit__(self, *exc):
        if self.run.poll() is None:
            self.run.send_signal(signal.SIGINT)
            self.run.wait(30)
        if self.c:
            self.c.close()

    def until_episode(self, n):
        self.test.assertTrue(self.c.spin_until(lambda: any(e >= n for _, e, _ in self.seen), 60), f"no episode {n}")

    def served_again_after(self, t0):
        """Seconds from `t0` to the first episode started more than 0.5 s after it (within 30 s)."""
        starts = lambda: [t for t, _, o in self.seen if t > t0 + 0.5 and o == EpisodeStatus.RUNNING]
        self.test.assertTrue(self.c.spin_until(lambda: bool(starts()), 30), "the graph did not serve again")
        return starts()[0] - t0

    def node_pids(self):
        """{node name: pid} of this run's live nodes (their command lines name its config)."""
        pids = {}
        for p in os.listdir("/proc"):
            try:
                with open(f"/proc/{p}/cmdline", "rb") as h:
                    argv = h.read().split(b"\0")
            except (OSError, ValueError):
                continue
            name = os.path.basename(argv[0]).decode(errors="replace") if argv else ""
            if name in ("khepera_sim", "cfcs_brain") and f"config_file:={self.cfg}".encode() in argv:
                pids[name] = int(p)
        return pids

    def finish(self):
        """Waits for the run's end: exit 0 through a restart, and the CSVs of the in-process run.
        Returns the launcher's stderr."""
        _, err = self.run.communicate(timeout=300)
        self.test.assertEqual(self.run.returncode, 0, err[-3000:])
        self.test.assertIn("nodes restarted", err)
        ref = in_process_files(self.cfg, 3, os.path.join(self.tmp, "inproc"))
        self.test.assertEqual(read_run(self.out), ref, "the run differs from the in-process one")
        return err


class DatagramTest(unittest.TestCase):
    """RustDDS 0.15.1's DATA_FRAG bug (docs/UPSTREAM.md): one datagram claiming a 4 GiB sample
    kills both nodes (under cfcs_launch.py's address-space limit, at once). The supervising launcher
    restarts the graph, the brain resumes from its checkpoint, the orchestrator runs the
    interrupted episode again: the run's CSVs equal the in-process run, nothing lost, nothing
    learned twice."""

    def test_the_supervised_graph_serves_again_and_loses_nothing(self):
        import socket
        with SupervisedRun(self, "cfcs-datagram-", "--max-memory", "2048") as r:
            r.until_episode(4)
            sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
            sock.setsockopt(socket.IPPROTO_IP, socket.IP_MULTICAST_IF, socket.inet_aton("127.0.0.1"))
            sock.setsockopt(socket.IPPROTO_IP, socket.IP_MULTICAST_LOOP, 1)
            t_sent = time.monotonic()
            sock.sendto(DATAGRAM, ("239.255.0.1", 7400 + 250 * r.d))
            sock.close()
            # Serving again: an episode starts after the restart.
            back = r.served_again_after(t_sent)
            r.finish()
            died = [f for f in r.logs.values() if "memory allocation of 4294967280 bytes failed" in file_text(f)]
            self.assertTrue(died, "no node died of the datagram (did it arrive?)")
            print(f"\n  datagram: {len(died)} node(s) aborted on it; the graph served again {back:.2f} s after it, "
                  f"and the run's CSVs equal the in-process run")
            self.assertLess(back, 10.0)


class PinTest(unittest.TestCase):
    """`cfcs_launch.py --pin SIM,BRAIN` runs each node on its CPU, the threads RustDDS starts in it
    included, and so does the graph its supervisor restarts; the run equals the in-process
    one. `--pin` alone takes the first two CPUs the launcher may use; a CPU outside them is
    refused before anything starts."""

    def test_pinned_nodes_stay_pinned_through_a_restart(self):
        from sim_py import cfcs_launch as launcher
        allowed = sorted(os.sched_getaffinity(0))
        self.assertEqual(launcher.pin_cpus("auto", {3}), (3, 3))
        self.assertEqual(launcher.pin_cpus("auto", {5, 1, 3}), (1, 3))
        self.assertRaises(ValueError, launcher.pin_cpus, f"{allowed[0]},{max(allowed) + 1}", set(allowed))
        self.assertRaises(ValueError, launcher.pin_cpus, "0", set(allowed))
        # The reverse of --pin's default where there are two CPUs: the spec is what counts.
        want = {"khepera_sim": allowed[-1], "cfcs_brain": allowed[0]}
        spec = f"{want['khepera_sim']},{want['cfcs_brain']}"

        def affinities():
            pids = r.node_pids()
            self.assertEqual(set(pids), set(want), "both nodes found")
            return {n: sorted(os.sched_getaffinity(p)) for n, p in pids.items()}, pids

        with SupervisedRun(self, "cfcs-pin-", "--pin", spec) as r:
            r.until_episode(3)
            (first, pids) = affinities()
            self.assertEqual(first, {n: [c] for n, c in want.items()})
            # Every thread of the brain, RustDDS's among them.
            tids = os.listdir(f"/proc/{pids['cfcs_brain']}/task")
            self.assertGreater(len(tids), 1)
            self.assertTrue(all(os.sched_getaffinity(int(t)) == {want["cfcs_brain"]} for t in tids))
            t_kill = time.monotonic()
            os.kill(pids["cfcs_brain"], signal.SIGKILL)
            r.served_again_after(t_kill)
            (again, new) = affinities()
            self.assertNotEqual(new["cfcs_brain"], pids["cfcs_brain"], "the brain was restarted")
            self.assertEqual(again, {n: [c] for n, c in want.items()})
            err = r.finish()
            self.assertIn(f"launch: pinned khepera_sim to CPU {want['khepera_sim']}, cfcs_brain to CPU "
                          f"{want['cfcs_brain']}", err)
            print(f"\n  pin: simulator on CPU {want['khepera_sim']}, brain on CPU {want['cfcs_brain']} "
                  f"({len(tids)} threads), before and after a restart; the run's CSVs equal the in-process run")
        bad = subprocess.run([sys.executable, os.path.join(ROOT, "sim_py", "cfcs_launch.py"), "--pin",
                              f"{allowed[0]},{max(allowed) + 1}", "--out", tempfile.mkdtemp(prefix="cfcs-pin-bad-")],
                             capture_output=True, text=True, timeout=60)
        self.assertEqual(bad.returncode, 2)
        self.assertIn("is not one this launcher may run on", bad.stderr)


class StopContinueTest(unittest.TestCase):
    """RustDDS 0.15.1 ends its participant's event loop, or its discovery thread's, when that
    loop's poll is interrupted, as Linux does to a stopped and continued process (Ctrl-Z and
    `fg`, `kill -STOP`, a debugger attaching; docs/UPSTREAM.md): the node ran on deaf and mute
    (the run hung) or without discovery. Each node watches both loops and exits once one has
    ended; the supervising launcher restarts the graph,
    and the run's CSVs equal the in-process run."""

    def test_a_stopped_and_continued_graph_is_restarted_and_loses_nothing(self):
        with SupervisedRun(self, "cfcs-stopcont-") as r:
            r.until_episode(4)
            pids = list(r.node_pids().values())
            self.assertEqual(len(pids), 2, "both nodes found")
            t_stop = time.monotonic()
            for pid in pids:
                os.kill(pid, signal.SIGSTOP)
            time.sleep(0.3)
            for pid in pids:
                os.kill(pid, signal.SIGCONT)
            back = r.served_again_after(t_stop)
            r.finish()
            noticed = [n for n, f in r.logs.items() if "event loop has stopped" in file_text(f)]
            self.assertTrue(noticed, "no node noticed its event loop end")
            print(f"\n  stop/continue: {', '.join(noticed)} noticed the event loop's end; the graph served "
                  f"again {back:.2f} s after the stop, and the run's CSVs equal the in-process run")


class RemoteDatagramTest(unittest.TestCase):
    """Localhost-only discovery: RustDDS binds 0.0.0.0, so the nodes filter their UDP sockets to
    datagrams from 127.0.0.0/8 (crates/cfcs-ros/src/loopback.rs). The killing DATA_FRAG from
    another address (10.9.0.1, added to lo in the test's private network namespace, standing for
    another host), sent to every RTPS port of the domain, leaves both nodes alive and serving;
    the same datagram from 127.0.0.1 still kills them, so the filter made the difference."""

    def test_another_hosts_datagram_never_reaches_the_nodes(self):
        import socket
        r = subprocess.run(["ip", "addr", "add", "10.9.0.1/32", "dev", "lo"], capture_output=True, text=True)
        if r.returncode != 0 and "File exists" not in r.stderr:
            self.skipTest(f"no private network namespace to add an address in: {r.stderr.strip()}")
        d, cfg, tmp, sim, brain, c = tiny_graph("cfcs-remote-", max_memory_mb=2048)
        try:
            for p in (sim, brain):
                with open(p.log_path) as f:
                    self.assertRegex(f.read(), r"localhost-only: [4-9]\d* UDP sockets take datagrams from 127")
            base = 7400 + 250 * d
            # SPDP multicast, then per participant id the discovery and user unicast ports.
            ports = [base] + [base + 10 + 2 * i + k for i in range(6) for k in (0, 1)]
            remote = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
            remote.bind(("10.9.0.1", 0))
            # The route works: an unfiltered socket hears the remote address.
            probe = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
            probe.bind(("0.0.0.0", 0))
            probe.settimeout(2)
            remote.sendto(b"probe", ("127.0.0.1", probe.getsockname()[1]))
            self.assertEqual(probe.recvfrom(16)[1][0], "10.9.0.1")
            probe.close()
            remote.setsockopt(socket.IPPROTO_IP, socket.IP_MULTICAST_LOOP, 1)
            remote.sendto(DATAGRAM, ("239.255.0.1", base))
            for dst in ("127.0.0.1", "10.9.0.1"):
                for port in ports:
                    remote.sendto(DATAGRAM, (dst, port))
            remote.close()
            c.spin_until(lambda: False, 1.5)
            self.assertIsNone(sim.p.poll(), f"the simulator died\n{sim.tail()}")
            self.assertIsNone(brain.p.poll(), f"the brain died\n{brain.tail()}")
            orch = orchestrator.Orchestrator(c.node, executor=c.executor)
            orch.wait_for_nodes(20)
            s = orchestrator.train(orch, orchestrator.load_config(cfg), 1, "ccs", os.path.join(tmp, "out"), progress=False)
            self.assertEqual(s["run"]["episodes"], 8, "the graph serves")
            # From loopback the datagram still kills them.
            local = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
            local.setsockopt(socket.IPPROTO_IP, socket.IP_MULTICAST_IF, socket.inet_aton("127.0.0.1"))
            local.setsockopt(socket.IPPROTO_IP, socket.IP_MULTICAST_LOOP, 1)
            local.sendto(DATAGRAM, ("239.255.0.1", base))
            local.close()
            self.assertTrue(c.spin_until(lambda: sim.p.poll() is not None and brain.p.poll() is not None, 10),
                            "the loopback datagram did not kill the nodes: was the remote one harmless?")
            print(f"\n  remote datagram: sent from 10.9.0.1 to the SPDP group and {2 * len(ports)} RTPS ports, both nodes alive and "
                  f"served 8 episodes after it; from 127.0.0.1 it killed both")
        finally:
            sim.stop()
            brain.stop()
            c.close()


class InterruptTest(unittest.TestCase):
    def test_ctrl_c_writes_the_episodes_done_so_far(self):
        """Ctrl-C (or the launcher's SIGINT) during an episode: train() writes the episodes and
        intervals done, marks the run interrupted, and raises nothing."""
        from types import SimpleNamespace as NS

        class Orch:
            calls = 0
            first_answer = None  # as an Orchestrator before the graph's first answer
            between, final_at = 0.0, None

            def episode(self, seed, ep, timeout):
                self.calls += 1
                if self.calls == 7:
                    raise KeyboardInterrupt
                return (NS(outcome=EpisodeStatus.SUCCESS, steps=10 + ep, reward=1.0, collisions=0),
                        NS(distinct_rules=3, biased_decisions=0, covered_decisions=0, replacements=0,
                           covers=0, mean_strength=1.0))
        tmp = tempfile.mkdtemp(prefix="cfcs-interrupt-")
        cfg = orchestrator.load_config(write_config(tmp))  # 4 episodes per interval
        s = orchestrator.train(Orch(), cfg, 1, "ccs", tmp, progress=False)
        self.assertTrue(s["run"]["interrupted"])
        self.assertEqual((s["run"]["episodes"], s["run"]["steps"]), (6, sum(10 + e for e in range(1, 7))))
        with open(os.path.join(tmp, "episodes.csv")) as f:
            self.assertEqual(len(f.read().splitlines()), 1 + 6)
        with open(os.path.join(tmp, "intervals.csv")) as f:
            self.assertEqual(len(f.read().splitlines()), 1 + 1, "only the interval completed")
        with open(os.path.join(tmp, "summary.md")) as f:
            self.assertIn("interrupted (Ctrl-C) after 6 episodes", f.read())


class UndecodableTest(unittest.TestCase):
    def test_every_malformed_message_read_is_counted(self):
        """Malformed CDR (a valid encapsulation header, then too few bytes) on cmd_vel, a range
        and the image, paced so that no reader's keep-last history overflows: each node counts
        every one. (In a flood, a reader's history replaces samples the node has not taken yet,
        valid or not: those never reach the node, so they are not counted.)"""
        _, _, _, sim, brain, c = tiny_graph("cfcs-undecodable-")
        try:
            n = c.node
            diags = []
            n.create_subscription(DiagnosticArray, "/diagnostics", diags.append, QOS)
            pubs = [n.create_publisher(Twist, "/cmd_vel", QOS), n.create_publisher(Range, "/ir3", QOS),
                    n.create_publisher(Image, "/camera/image_raw", QOS)]
            self.assertTrue(c.spin_until(lambda: all(p.get_subscription_count() > 0 for p in pubs), 10))
            c.spin_until(lambda: False, 0.5)  # the readers have matched this writer too
            bad = b"\x00\x01\x00\x00\x01\x02\x03"  # CDR little-endian header, 3 bytes of body
            N = 40
            for _ in range(N):
                for p in pubs:
                    p.publish(bad)
                c.spin_until(lambda: False, 0.01)
            counts = lambda: (diag_values(diags, "simulator").get("undecodable_commands"),
                              diag_values(diags, "brain").get("rejected_undecodable"))
            c.spin_until(lambda: counts() == (str(N), str(2 * N)), 5)
            self.assertEqual(counts(), (str(N), str(2 * N)),
                             f"sim {diag_values(diags, 'simulator')}, brain {diag_values(diags, 'brain')}")
            print(f"\n  undecodable: {N} twists, {N} ranges, {N} images sent; counted {counts()}")
            self.assertIsNone(sim.p.poll())
            self.assertIsNone(brain.p.poll())
        finally:
            self.assertEqual(sim.stop()[0], 0)
            self.assertEqual(brain.stop()[0], 0)
            c.close()


class LostCommandTest(unittest.TestCase):
    def test_with_every_command_lost_the_repeats_make_the_same_run(self):
        """Lock-step with every cmd_vel lost (the simulator's remapped to a topic nobody
        publishes on): each perception is sent again after resend_period, the brain answers it
        again with its command on cmd_vel_repeat, and that steps the world, once a perception,
        so the run's CSVs equal the in-process run."""
        d, tmp = fresh_domain(), tempfile.mkdtemp(prefix="cfcs-lostcmd-")
        cfg = write_config(tmp)
        common = ["--ros-args", "-p", f"config_file:={cfg}", "-p", "diagnostics_period:=0.2"]
        sim = Proc("khepera_sim", common + ["-r", "cmd_vel:=cmd_vel_lost", "-p", "resend_period:=0.01"],
                   d, tmp)
        brain = Proc("cfcs_brain", common, d, tmp)
        up(sim, brain)
        c = Client(d)
        try:
            diags = []
            c.node.create_subscription(DiagnosticArray, "/diagnostics", diags.append, QOS)
            orch = orchestrator.Orchestrator(c.node, executor=c.executor)
            orch.wait_for_nodes(20)
            out = os.path.join(tmp, "ros")
            t0 = time.monotonic()
            s = orchestrator.train(orch, orchestrator.load_config(cfg), 1, "ccs", out, progress=False)
            dt = time.monotonic() - t0
            self.assertEqual(read_run(out), in_process_files(cfg, 1, os.path.join(tmp, "inproc")),
                             "every step by a repeat, the same run")
            steps = s["run"]["steps"]
            counted = lambda: all(diag_values(diags, n).get("steps") == str(steps) for n in ("simulator", "brain"))
            self.assertTrue(c.spin_until(counted, 5), (diag_values(diags, "simulator"), diag_values(diags, "brain")))
            sv, bv = diag_values(diags, "simulator"), diag_values(diags, "brain")
            self.assertEqual(int(sv["repeats"]), steps, sv)
            self.assertGreaterEqual(int(sv["resends"]), steps, sv)
            self.assertGreaterEqual(int(bv["repeated_commands"]), steps, bv)
            print(f"\n  every command lost: {steps} steps in {dt:.1f} s, each by a repeat "
                  f"({sv['resends']} resends, {sv['ignored_repeats']} repeats ignored)")
        finally:
            self.assertEqual(sim.stop()[0], 0)
            self.assertEqual(brain.stop()[0], 0)
            c.close()


class PreemptiveForeignTest(unittest.TestCase):
    def test_a_stranger_commanding_before_the_brain_does_not_keep_the_world(self):
        """In lock-step a publisher that commands before the brain is up pairs (no brain is
        known yet) and steps the world; once the brain's ros_discovery_info names /cfcs_brain,
        the brain takes over at once, although the stranger never falls silent."""
        from cfcs_msgs.srv import ResetEpisode
        d, tmp = fresh_domain(), tempfile.mkdtemp(prefix="cfcs-preempt-")
        cfg = write_config(tmp, "[sim.episode]\nmax_steps = 1000000\n")
        common = ["--ros-args", "-p", f"config_file:={cfg}", "-p", "diagnostics_period:=0.2"]
        sim = Proc("khepera_sim", common, d, tmp)
        brain = None
        up(sim)
        c = Client(d)
        try:
            n = c.node
            odoms, diags = [], []
            n.create_subscription(Odometry, "/odom", odoms.append, QOS)
            n.create_subscription(DiagnosticArray, "/diagnostics", diags.append, QOS)
            cmd = n.create_publisher(Twist, "/cmd_vel", QOS)
            stop = Twist()
            stop.linear.y = MARK
            n.create_timer(0.002, lambda: cmd.publish(stop))  # a stranger: "stand still"
            reset = n.create_client(ResetEpisode, "/reset_episode")
            self.assertTrue(c.call(reset, ResetEpisode.Request(run_seed=1, episode=1)).success)
            pos = lambda o: (o.pose.pose.position.x, o.pose.pose.position.y)
            self.assertTrue(c.spin_until(lambda: len(odoms) > 100, 20), sim.tail())
            start = pos(odoms[0])
            self.assertTrue(all(pos(o) == start for o in odoms), "the stranger's stops step the world")
            stepped_by_stranger = len(odoms)
            brain = Proc("cfcs_brain", common, d, tmp)
            up(brain)
            t_up = time.monotonic()
            moved = lambda: any(pos(o) != start for o in odoms)
            self.assertTrue(c.spin_until(moved, 10), f"the brain never stepped the world\n{sim.tail()}")
            took = time.monotonic() - t_up
            c.spin_until(lambda: False, 0.5)
            sv = diag_values(diags, "simulator")
            self.assertEqual(sv.get("brain_participants"), "1", sv)
            self.assertGreaterEqual(int(sv["re_paired"]), 1, sv)
            self.assertGreater(int(sv["foreign_commands"]), 0, sv)
            with open(sim.log_path) as f:
                self.assertIn("/cfcs_brain found", f.read())
            print(f"\n  pre-emptive stranger: it stepped {stepped_by_stranger}+ steps alone; the brain moved the "
                  f"robot {took:.2f} s after it was up; {sv['foreign_commands']} foreign twists ignored, "
                  f"re-paired {sv['re_paired']} time(s)")
        finally:
            self.assertEqual(sim.stop()[0], 0)
            if brain:
                self.assertEqual(brain.stop()[0], 0)
            c.close()


class SimRestartTest(unittest.TestCase):
    """A khepera_sim restarted under a running brain (its clock starts again): the brain takes
    the new stamps as a new time base and commands again at once, in both clock modes."""

    def restart(self, sim_args, lock_step):
        from cfcs_msgs.srv import ResetEpisode
        d = fresh_domain()
        tmp = tempfile.mkdtemp(prefix="cfcs-restart-")
        sim = Proc("khepera_sim", sim_args, d, tmp)
        brain = Proc("cfcs_brain", [], d, tmp)
        c = None
        try:
            up(sim, brain)
            c = Client(d)
            cmds, percs = [], []
            c.node.create_subscription(Twist, "/cmd_vel", lambda m: cmds.append(time.monotonic()), QOS)
            c.node.create_subscription(Image, "/camera/image_raw", lambda m: percs.append(time.monotonic()), QOS)
            reset = c.node.create_client(ResetEpisode, "/reset_episode")
            if lock_step:
                self.assertTrue(c.call(reset, ResetEpisode.Request(run_seed=1, episode=1)).success)
            self.assertTrue(c.spin_until(lambda: len(cmds) > 20, 30), brain.tail())
            sim.stop(signal.SIGKILL)
            sim = Proc("khepera_sim", sim_args, d, tmp)
            up(sim)
            n, t_up = len(cmds), time.monotonic()
            if lock_step:
                # As the orchestrator does: retry until the new server has matched this client
                # (the dead server's endpoints linger in the graph until its lease ends, and a
                # request sent before the new one matched is lost).
                deadline, ok = time.monotonic() + 30, False
                while not ok and time.monotonic() < deadline:
                    try:
                        ok = c.call(reset, ResetEpisode.Request(run_seed=1, episode=2), timeout=2.0).success
                    except TimeoutError:
                        pass
                self.assertTrue(ok, sim.tail())
            self.assertTrue(c.spin_until(lambda: len(cmds) > n + 5, 20),
                            f"no commands after the restart\n{brain.tail()}")
            # Readers match the new simulator at their own pace (this client's, the brain's): a
            # perception sent before the brain matched is sent again (lock-step resends it).
            # Measured: from the last perception this client saw before the brain's next
            # command, the one the brain answered.
            self.assertTrue(c.spin_until(lambda: any(t >= t_up for t in percs), 10), "no new perception")
            seen_first = next(t for t in percs if t >= t_up)
            self.assertTrue(c.spin_until(lambda: any(t >= seen_first for t in cmds[n:]), 5))
            first = next(t for t in cmds[n:] if t >= seen_first)
            seen = max(t for t in percs if seen_first <= t <= first)
            print(f"\n  {'lock-step' if lock_step else 'real time'}: commands again "
                  f"{first - seen:.3f} s after the new simulator's perception, "
                  f"{first - t_up:.2f} s after it was up")
            self.assertLess(first - seen, 1.0)
            with open(brain.log_path) as f:
                self.assertIn("went back in time", f.read())
            rc, _ = brain.stop()
            self.assertEqual(rc, 0)
        finally:
            if c:
                c.close()
            sim.stop()
            brain.stop()

    def test_real_time(self):
        self.restart(["--ros-args", "-p", "clock_mode:=real_time"], lock_step=False)

    def test_lock_step(self):
        self.restart([], lock_step=True)


class CheckpointKillTest(unittest.TestCase):
    def test_checkpoint_killed_mid_write_is_never_corrupt(self):
        tmp = tempfile.mkdtemp(prefix="cfcs-ros-test-")
        ckpt = os.path.join(tmp, "state.json")
        rounds, leftovers = 0, 0
        rng = random.Random(5)
        # Until two kills have landed mid-write (a temporary file left behind proves it): the
        # test is about those, so it asserts they happened. About one kill in 5-15 landed
        # mid-write when this was written, but later runs saw 2 in 54, 0 in 60 (a fresh clone's
        # debug build), 2 in 117 and 2 in 170, so the rounds go on to 600: at one kill in 85,
        # none in 600 has a chance of about 0.1 %. A round takes some 0.4 s.
        # One domain for every round (ids run out at 232): a SIGKILLed brain sends nothing more,
        # so the next round's fresh client discovers only the new one.
        d = fresh_domain()
        while leftovers < 2 and rounds < 600:
            rounds += 1
            b = Proc("cfcs_brain", ["--ros-args", "-p", f"checkpoint_path:={ckpt}", "-p", "resume:=true"], d, tmp)
            up(b)
            c = Client(d)
            try:
                save = c.node.create_client(StateFile, "/cfcs/save_state")
                self.assertTrue(save.wait_for_service(timeout_sec=20))
                # Saves back to back, then SIGKILL at a random moment among them.
                futs = [save.call_async(StateFile.Request(path="")) for _ in range(40)]
                c.spin_until(lambda: any(f.done() for f in futs), 10)
                c.spin_until(lambda: False, rng.uniform(0.0, 0.05))
                b.stop(signal.SIGKILL)
            finally:
                c.close()
            with open(ckpt) as f:
                state = json.load(f)  # never a partial file
            self.assertIn("rules", state)
            left = [x for x in os.listdir(tmp) if x.startswith(".state.json.tmp-")]
            leftovers += len(left)
            for x in left:
                os.remove(os.path.join(tmp, x))
        print(f"\n  checkpoints: {rounds} SIGKILLs during back-to-back saves; the checkpoint parsed every time; "
              f"{leftovers} kills landed mid-write (a temporary file left, the checkpoint intact)")
        self.assertGreaterEqual(leftovers, 1, "no kill landed mid-write: the test proved nothing")


class ParallelGraphsTest(unittest.TestCase):
    def test_four_graphs_at_once_without_cross_talk(self):
        tmp = tempfile.mkdtemp(prefix="cfcs-ros-test-")
        # The rule GA runs every 40 decisions, so that each graph's learner state is compared too.
        cfg = write_config(tmp, "interval_episodes = 3\nmax_intervals = 2\n[sim.episode]\nmax_steps = 30\n"
                                "[learner.rule_ga]\ninterval = 40\n")
        graphs = []
        for seed in (1, 2, 3, 4):
            d = fresh_domain()
            common = ["--ros-args", "-p", f"config_file:={cfg}"]
            graphs.append((seed, d, Proc("khepera_sim", common, d, tmp),
                           Proc("cfcs_brain", common + ["-p", f"seed:={seed}"], d, tmp)))
        for _, _, s, b in graphs:
            up(s, b)
        t0 = time.monotonic()
        orchs = [(seed, subprocess.Popen([sys.executable, os.path.join(ROOT, "sim_py", "orchestrator.py"),
                                          "--config", cfg, "--seed", str(seed),
                                          "--out", os.path.join(tmp, f"ros{seed}")], env=node_env(d),
                                         stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True))
                 for seed, d, _, _ in graphs]
        try:
            for seed, p in orchs:
                _, err = p.communicate(timeout=240)
                self.assertEqual(p.returncode, 0, err)
            wall = time.monotonic() - t0
            for seed, *_ in graphs:
                inproc = os.path.join(tmp, f"in{seed}")
                self.assertEqual(read_run(os.path.join(tmp, f"ros{seed}")), in_process_files(cfg, seed, inproc),
                                 f"graph of seed {seed} saw another graph's messages")
                ros = learner_state(os.path.join(tmp, f"ros{seed}", "learner_state.json"))
                local = learner_state(os.path.join(inproc, "learner_state.json"))
                self.assertGreater(local["counters"]["ga_runs"], 0)
                self.assertEqual(ros, local, f"graph of seed {seed}: the same learner as in process")
            print(f"\n  parallel: 4 graphs (12 processes) at once in {wall:.1f} s, each equal to its in-process run")
        finally:
            for _, _, s, b in graphs:
                s.stop()
                b.stop()


if __name__ == "__main__":
    unittest.main()
