"""Integration tests of the node set: khepera_sim and cfcs_brain as separate processes, checked
from rclpy: graph (topics, types, QoS), message contents, services, parameters, the episode
loop, equivalence with the in-process `cfcs train`, missing nodes and clean shutdown."""

import math
import os
import signal
import subprocess
import sys
import tempfile
import time
import unittest

from graph import (BIN, LEARNING, ROOT, TINY, Client, Proc, fresh_domain, in_process_files, learner_state,
                   node_env, read_run, up, write_config)

from rcl_interfaces.msg import Parameter, ParameterType, ParameterValue
from rcl_interfaces.srv import GetParameters, SetParameters
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy, qos_profile_sensor_data

from cfcs_msgs.msg import EpisodeStatus, RuleBase
from cfcs_msgs.srv import EndEpisode, ResetEpisode, StateFile
from diagnostic_msgs.msg import DiagnosticArray
from nav_msgs.msg import Odometry
from rcl_interfaces.msg import Log
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import Image, Range

EXPECTED_TOPICS = {
    "/ir0": "sensor_msgs/msg/Range", "/ir7": "sensor_msgs/msg/Range",
    "/camera/image_raw": "sensor_msgs/msg/Image", "/odom": "nav_msgs/msg/Odometry",
    "/clock": "rosgraph_msgs/msg/Clock", "/cmd_vel": "geometry_msgs/msg/Twist",
    "/cmd_vel_repeat": "geometry_msgs/msg/Twist",
    "/episode_status": "cfcs_msgs/msg/EpisodeStatus", "/cfcs/rules": "cfcs_msgs/msg/RuleBase",
    "/cfcs/reward": "std_msgs/msg/Float64", "/diagnostics": "diagnostic_msgs/msg/DiagnosticArray",
}


def reliable(depth=10):
    return QoSProfile(depth=depth, reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.VOLATILE)


class Graph(unittest.TestCase):
    """One sim and one brain in a fresh domain, shared by the tests of a class."""
    brain_params = []
    sim_params = []
    ros_args = []  # both nodes, e.g. remappings
    config_text = TINY

    @classmethod
    def brain_args(cls):
        return ["-p", f"config_file:={cls.config}"] + cls.brain_params

    @classmethod
    def setUpClass(cls):
        cls.domain = fresh_domain()
        cls.tmp = tempfile.mkdtemp(prefix="cfcs-ros-test-")
        cls.config = write_config(cls.tmp, cls.config_text)
        common = ["--ros-args"] + cls.ros_args
        cls.sim = Proc("khepera_sim", common + ["-p", f"config_file:={cls.config}"] + cls.sim_params,
                       cls.domain, cls.tmp)
        cls.brain = Proc("cfcs_brain", common + cls.brain_args(), cls.domain, cls.tmp)
        up(cls.sim, cls.brain)
        cls.c = Client(cls.domain)

    @classmethod
    def tearDownClass(cls):
        cls.sim.stop()
        cls.brain.stop()
        cls.c.close()


class NodeSetTest(Graph):
    brain_params = ["-p", "seed:=9", "-p", "rules_period:=10",
                    "-p", "diagnostics_period:=0.2"]

    def test_a_topics_types_and_qos(self):
        node = self.c.node

        # ros2-client's own spinner also reads /clock, typed builtin_interfaces/msg/Time.
        def have():
            t = dict(node.get_topic_names_and_types())
            return all(v in t.get(k, []) for k, v in EXPECTED_TOPICS.items())
        ok = self.c.spin_until(have, 20)
        self.assertTrue(ok, f"topics seen: {node.get_topic_names_and_types()}\n{self.sim.tail()}")
        names = self.c.spin_until(
            lambda: {"khepera_sim", "cfcs_brain"} <= set(node.get_node_names()), 10)
        self.assertTrue(names, node.get_node_names())
        for topic in ("/ir0", "/camera/image_raw", "/cmd_vel"):
            infos = node.get_publishers_info_by_topic(topic)
            self.assertEqual(len(infos), 1, topic)
            self.assertEqual(infos[0].qos_profile.reliability, ReliabilityPolicy.RELIABLE, topic)
            self.assertEqual(infos[0].qos_profile.durability, DurabilityPolicy.VOLATILE, topic)
        self.assertEqual(node.get_publishers_info_by_topic("/cmd_vel")[0].node_name, "cfcs_brain")
        sub_nodes = {i.node_name for i in node.get_subscriptions_info_by_topic("/ir3")}
        self.assertIn("cfcs_brain", sub_nodes)
        # The brain reads sensors best effort (REP 2003), which keeps the simulator's writer
        # histories bounded (LockStepMemoryTest).
        for topic in ("/ir3", "/camera/image_raw"):
            subs = [i for i in node.get_subscriptions_info_by_topic(topic) if i.node_name == "cfcs_brain"]
            self.assertEqual([i.qos_profile.reliability for i in subs], [ReliabilityPolicy.BEST_EFFORT], topic)
        # The simulator reads commands best effort (any publisher; no acknowledgement a step),
        # and the brain's repeats of them on /cmd_vel_repeat.
        for topic in ("/cmd_vel", "/cmd_vel_repeat"):
            subs = [i for i in node.get_subscriptions_info_by_topic(topic) if i.node_name == "khepera_sim"]
            self.assertEqual([i.qos_profile.reliability for i in subs], [ReliabilityPolicy.BEST_EFFORT], topic)
        self.assertEqual([(i.node_name, i.qos_profile.reliability) for i in node.get_publishers_info_by_topic("/cmd_vel_repeat")],
                         [("cfcs_brain", ReliabilityPolicy.BEST_EFFORT)])

    def test_a_clock_carries_the_documented_two_types(self):
        """The documented state of /clock (README, docs/UPSTREAM.md): our simulator publishes it
        typed rosgraph_msgs/msg/Clock, and ros2-client 0.12.1's spinner in each node reads it
        typed builtin_interfaces/msg/Time, with no publisher of that type. If ros2-client fixes
        its type, this test fails: then the README's limitation goes."""
        node = self.c.node
        types = lambda: dict(node.get_topic_names_and_types()).get("/clock", [])
        both = {"rosgraph_msgs/msg/Clock", "builtin_interfaces/msg/Time"}
        self.assertTrue(self.c.spin_until(lambda: set(types()) == both, 20), types())
        pubs = lambda: [(p.node_name, p.topic_type) for p in node.get_publishers_info_by_topic("/clock")]
        mine = [("khepera_sim", "rosgraph_msgs/msg/Clock")]
        self.assertTrue(self.c.spin_until(lambda: pubs() == mine, 10), pubs())
        subs = {(s.node_name, s.topic_type) for s in node.get_subscriptions_info_by_topic("/clock")}
        self.assertTrue(subs, "the spinners' readers")
        self.assertTrue(all(t == "builtin_interfaces/msg/Time" for _, t in subs), subs)

    def test_b_parameters(self):
        get = self.c.node.create_client(GetParameters, "/khepera_sim/get_parameters")
        r = self.c.call(get, GetParameters.Request(names=["clock_mode", "cmd_timeout", "use_sim_time"]))
        self.assertEqual(r.values[0].string_value, "lock_step")
        self.assertAlmostEqual(r.values[1].double_value, 0.5)
        self.assertEqual(r.values[2].type, ParameterType.PARAMETER_BOOL)
        bget = self.c.node.create_client(GetParameters, "/cfcs_brain/get_parameters")
        r = self.c.call(bget, GetParameters.Request(names=["seed", "arm", "config_file"]))
        self.assertEqual(r.values[0].integer_value, 9)
        self.assertEqual(r.values[1].string_value, "ccs")
        self.assertEqual(r.values[2].string_value, self.config)
        bset = self.c.node.create_client(SetParameters, "/cfcs_brain/set_parameters")

        def p(name, **v):
            return Parameter(name=name, value=ParameterValue(**v))
        r = self.c.call(bset, SetParameters.Request(parameters=[
            p("seed", type=ParameterType.PARAMETER_INTEGER, integer_value=5),
            p("learning", type=ParameterType.PARAMETER_INTEGER, integer_value=0),
            p("learning", type=ParameterType.PARAMETER_BOOL, bool_value=False),
            p("learning", type=ParameterType.PARAMETER_BOOL, bool_value=True)]))
        self.assertFalse(r.results[0].successful)
        self.assertIn("read-only", r.results[0].reason)
        self.assertFalse(r.results[1].successful, "wrong type refused")
        self.assertTrue(r.results[2].successful, r.results[2].reason)
        self.assertTrue(r.results[3].successful)
        r = self.c.call(bget, GetParameters.Request(names=["seed", "learning"]))
        self.assertEqual(r.values[0].integer_value, 9, "refused change kept the old value")
        self.assertTrue(r.values[1].bool_value)

    def test_c_episode_messages_and_services(self):
        node, got = self.c.node, {"ir": [], "img": [], "odom": [], "status": [], "rules": [], "diag": [], "clock": []}
        node.create_subscription(Range, "/ir2", got["ir"].append, qos_profile_sensor_data)
        node.create_subscription(Image, "/camera/image_raw", got["img"].append, reliable(5))
        node.create_subscription(Odometry, "/odom", got["odom"].append, reliable(5))
        node.create_subscription(EpisodeStatus, "/episode_status", got["status"].append, reliable())
        node.create_subscription(RuleBase, "/cfcs/rules", got["rules"].append, reliable())
        node.create_subscription(DiagnosticArray, "/diagnostics", got["diag"].append, reliable())
        # /clock read with its type named, as the README's workaround does.
        node.create_subscription(Clock, "/clock", got["clock"].append, qos_profile_sensor_data)
        # Wait until the simulator has matched this node's readers (rclpy has no API for the
        # publisher's side): a /diagnostics message from it shows its participant has processed
        # our reader announcements, which come together.
        self.c.spin_until(lambda: self.c.node.count_publishers("/episode_status") > 0, 10)
        from_sim = lambda: any(s.name.endswith("simulator") for d in got["diag"] for s in d.status)
        self.assertTrue(self.c.spin_until(from_sim, 10), "no /diagnostics from the simulator")
        reset = node.create_client(ResetEpisode, "/reset_episode")
        r1 = self.c.call(reset, ResetEpisode.Request(run_seed=9, episode=1))
        self.assertTrue(r1.success)
        ended = self.c.spin_until(lambda: any(s.outcome != EpisodeStatus.RUNNING for s in got["status"]), 60)
        self.assertTrue(ended, f"no episode end\n{self.brain.tail()}")
        st = [s for s in got["status"] if s.outcome != EpisodeStatus.RUNNING][0]
        self.assertEqual((st.episode, st.seed), (1, r1.seed))
        self.assertEqual(st.header.frame_id, "odom", "episode_status is in odometry's frame")
        self.assertGreater(st.steps, 0)
        self.assertLessEqual(st.steps, 40)
        end = node.create_client(EndEpisode, "/cfcs/end_episode")
        e = self.c.call(end, EndEpisode.Request(episode=1, reward=st.reward))
        self.assertTrue(e.success)
        self.assertEqual(e.decisions, st.steps, "one decision per simulated step")
        self.assertEqual(e.episodes, 1)
        # Message contents.
        self.assertTrue(self.c.spin_until(lambda: got["ir"] and got["img"] and got["odom"] and got["clock"], 10))
        ir = got["ir"][0]
        self.assertEqual(ir.radiation_type, Range.INFRARED)
        self.assertAlmostEqual(ir.field_of_view, math.pi / 2, places=5)
        self.assertEqual((ir.min_range, round(ir.max_range, 4)), (0.0, 0.05))
        self.assertTrue(math.isinf(ir.range) or 0.0 <= ir.range <= ir.max_range, ir.range)
        self.assertEqual(ir.header.frame_id, "ir2")
        img = got["img"][0]
        self.assertEqual((img.height, img.width, img.encoding, img.step, len(img.data)),
                         (60, 80, "rgb8", 240, 14400))
        o = got["odom"][-1]
        self.assertEqual((o.header.frame_id, o.child_frame_id), ("odom", "base_link"))
        q = o.pose.pose.orientation
        self.assertAlmostEqual(q.z * q.z + q.w * q.w, 1.0, places=6)
        # A repeat from the same client is a retry: answered, the episode not restarted.
        again = self.c.call(reset, ResetEpisode.Request(run_seed=9, episode=1))
        self.assertEqual((again.success, again.seed), (True, r1.seed))
        self.assertIn("retry", again.message)
        # Another client asking for the same (seed, episode) restarts it, in the same world.
        r2 = self.c.call(node.create_client(ResetEpisode, "/reset_episode"),
                         ResetEpisode.Request(run_seed=9, episode=1))
        self.assertEqual((r2.success, r2.message, r2.seed), (True, "", r1.seed))
        # Rule base and diagnostics.
        self.assertTrue(self.c.spin_until(lambda: got["rules"], 10))
        rb = got["rules"][-1]
        self.assertEqual(len(rb.rules), 100)
        self.assertEqual(len(rb.best_sequences), 3)
        self.assertTrue(all(len(s.rules) == 3 for s in rb.best_sequences))
        self.assertGreaterEqual(rb.fired_rule, 0)
        self.assertTrue(all(math.isfinite(r.strength) for r in rb.rules))
        self.assertTrue(self.c.spin_until(lambda: got["diag"], 10))
        names = {s.name for d in got["diag"] for s in d.status}
        self.assertIn("/cfcs_brain: brain", names)
        keys = {kv.key for d in got["diag"] for s in d.status for kv in s.values}
        self.assertTrue({"step_latency_mean_us", "rejected_inputs", "mean_strength"} <= keys, keys)
        # Save and load the learner state.
        path = os.path.join(self.tmp, "state.json")
        save = node.create_client(StateFile, "/cfcs/save_state")
        self.assertTrue(self.c.call(save, StateFile.Request(path=path)).success)
        load = node.create_client(StateFile, "/cfcs/load_state")
        self.assertTrue(self.c.call(load, StateFile.Request(path=path)).success)
        bad = self.c.call(load, StateFile.Request(path=os.path.join(self.tmp, "missing.json")))
        self.assertFalse(bad.success)
        self.assertIn("missing.json", bad.message)

    def test_z_clean_shutdown(self):
        rc_b, t_b = self.brain.stop(signal.SIGINT)
        rc_s, t_s = self.sim.stop(signal.SIGTERM)
        print(f"\n  shutdown: brain SIGINT -> exit {rc_b} in {t_b:.2f} s, sim SIGTERM -> exit {rc_s} in {t_s:.2f} s")
        self.assertEqual((rc_b, rc_s), (0, 0))
        for proc in (self.brain, self.sim):
            with open(proc.log_path) as f:
                errors = [line for line in f if " ERROR " in line or "\x1b[31mERROR" in line]
            self.assertEqual(errors, [], f"{proc.name} logged errors in a clean run")
        gone = self.c.spin_until(
            lambda: not ({"khepera_sim", "cfcs_brain"} & set(self.c.node.get_node_names())), 5)
        self.assertTrue(gone, self.c.node.get_node_names())


class EquivalenceTest(Graph):
    """The same seed in lock-step mode gives the same episodes and the same learner (strengths,
    activations, SLGA, random streams, counters) over DDS as in process, in a run where episodes
    succeed and the rule GA runs."""
    config_text = LEARNING
    brain_params = ["-p", "seed:=3"]

    def test_same_outcomes_and_learner_as_in_process(self):
        from sim_py import orchestrator
        out_ros = os.path.join(self.tmp, "ros")
        orch = orchestrator.Orchestrator(self.c.node, executor=self.c.executor)
        orch.wait_for_nodes(20)
        cfg = orchestrator.load_config(self.config)
        t0 = time.monotonic()
        s = orchestrator.train(orch, cfg, 3, "ccs", out_ros, progress=False)
        dt = time.monotonic() - t0
        state = orch.save_state(os.path.join(self.tmp, "ros_state.json"))
        inproc = os.path.join(self.tmp, "inproc")
        files = in_process_files(self.config, 3, inproc)
        ros, local = learner_state(state), learner_state(os.path.join(inproc, "learner_state.json"))
        c = local["counters"]
        successes = sum(int(row.split(",")[1]) for row in files["intervals.csv"].splitlines()[1:])
        print(f"\n  equivalence: {s['run']['episodes']} episodes ({successes} successes), {s['run']['steps']} steps, "
              f"{c['ga_runs']} GA runs, {c['replacements']} rules replaced over DDS in {dt:.1f} s")
        self.assertGreater(successes, 0, "the comparison includes successful episodes")
        self.assertGreater(c["ga_runs"], 0, "the comparison includes the rule GA")
        between = s["run"]["between_episodes_seconds"]
        self.assertTrue(0.0 < between < s["run"]["seconds"], f"time between episodes: {between} s")
        self.assertEqual(read_run(out_ros), files, "over DDS (first) vs in process")
        self.assertEqual(ros, local, "the same learner over DDS and in process")


class NamespacedGraphTest(Graph):
    """A graph under /robot1 with a remapped camera topic and the brain's parameters from a ROS
    params file (use_sim_time on): names, parameters, the episode loop, sim-time stamps, /rosout."""
    ros_args = ["-r", "__ns:=/robot1", "-r", "camera/image_raw:=cam"]

    @classmethod
    def brain_args(cls):
        params = os.path.join(cls.tmp, "brain.yaml")
        with open(params, "w") as f:
            f.write(f"/**:\n  ros__parameters:\n    config_file: {cls.config}\n"
                    "cfcs_brain:\n  ros__parameters:\n    seed: 4\n    use_sim_time: true\n"
                    "    diagnostics_period: 0.2\n")
        return ["--params-file", params]

    def test_names_params_loop_and_sim_time(self):
        from sim_py import orchestrator
        node = self.c.node
        want = {"/robot1/ir0": "sensor_msgs/msg/Range", "/robot1/cam": "sensor_msgs/msg/Image",
                "/robot1/cmd_vel": "geometry_msgs/msg/Twist", "/robot1/cfcs/rules": "cfcs_msgs/msg/RuleBase",
                "/robot1/episode_status": "cfcs_msgs/msg/EpisodeStatus"}
        ok = self.c.spin_until(lambda: all(
            v in dict(node.get_topic_names_and_types()).get(k, []) for k, v in want.items()), 30)
        self.assertTrue(ok, node.get_topic_names_and_types())
        self.assertNotIn("/camera/image_raw", dict(node.get_topic_names_and_types()))
        self.assertTrue(self.c.spin_until(
            lambda: ("cfcs_brain", "/robot1") in node.get_node_names_and_namespaces(), 10),
            node.get_node_names_and_namespaces())
        get = node.create_client(GetParameters, "/robot1/cfcs_brain/get_parameters")
        r = self.c.call(get, GetParameters.Request(names=["seed", "use_sim_time", "config_file"]))
        self.assertEqual((r.values[0].integer_value, r.values[1].bool_value, r.values[2].string_value),
                         (4, True, self.config), "values from the params file")
        diags, logs = [], []
        node.create_subscription(DiagnosticArray, "/diagnostics", diags.append, reliable())
        node.create_subscription(Log, "/rosout", logs.append, QoSProfile(
            depth=100, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL))
        clocks = []
        node.create_subscription(Clock, "/clock", clocks.append, qos_profile_sensor_data)
        orch = orchestrator.Orchestrator(node, "/robot1", executor=self.c.executor)
        orch.wait_for_nodes(20)
        out = os.path.join(self.tmp, "ros")
        before, t0 = len(clocks), time.monotonic()
        s = orchestrator.train(orch, orchestrator.load_config(self.config), 4, "ccs", out, progress=False)
        during, wall = len(clocks) - before, time.monotonic() - t0
        # /clock at most clock_rate (100) a wall-clock second, plus each episode's last one,
        # however fast lock-step runs.
        steps, episodes = s["run"]["steps"], s["run"]["episodes"]
        print(f"\n  /clock: {during} messages for {steps} steps of {episodes} episodes in {wall:.1f} s")
        self.assertLessEqual(during, 100 * (wall + 0.5) + episodes + 5)
        self.assertGreater(during, 0)
        self.assertEqual(read_run(out), in_process_files(self.config, 4, os.path.join(self.tmp, "inproc")),
                         "namespaced and remapped graph, same episodes")
        with open(self.sim.log_path) as f:
            self.assertIn("/robot1/cfcs_brain found", f.read(), "the sim's brain_node is in its namespace")
        # use_sim_time: the brain stamps /diagnostics with the simulator's clock (seconds since
        # the first step, 0.1 s per step), not the wall clock.
        brain_diag = lambda: [d for d in diags if any(st.name == "/robot1/cfcs_brain: brain" for st in d.status)]
        self.assertTrue(self.c.spin_until(brain_diag, 10))
        stamp = brain_diag()[-1].header.stamp
        self.assertLess(stamp.sec, 10_000, "sim time, not wall time")
        self.assertGreater(stamp.sec + stamp.nanosec * 1e-9, 0.0)
        # /rosout: a refused input is logged with the node's name.
        pub = node.create_publisher(Range, "/robot1/ir0", reliable(5))
        self.c.spin_until(lambda: pub.get_subscription_count() > 0, 10)
        bad = Range(max_range=0.05, range=float("nan"))
        deadline = time.monotonic() + 10
        seen = lambda: [m for m in logs if m.name == "cfcs_brain" and "refused" in m.msg]
        while not seen() and time.monotonic() < deadline:
            pub.publish(bad)
            self.c.spin_until(seen, 0.5)
        self.assertTrue(seen(), [(m.name, m.msg) for m in logs])
        self.assertEqual(seen()[0].level, Log.WARN)


class RealTimeTest(Graph):
    """real_time mode: the world runs on a timer; when the brain dies the wheels stop within the
    command timeout."""
    sim_params = ["-p", "clock_mode:=real_time", "-p", "cmd_timeout:=0.5"]

    def test_clock_runs_and_wheels_stop_without_commands(self):
        odoms, clocks = [], []
        self.c.node.create_subscription(Odometry, "/odom", odoms.append, reliable(50))
        self.c.node.create_subscription(Clock, "/clock", clocks.append, qos_profile_sensor_data)
        moving = lambda: odoms and (abs(odoms[-1].twist.twist.linear.x) > 0 or abs(odoms[-1].twist.twist.angular.z) > 0)
        self.assertTrue(self.c.spin_until(moving, 30), f"never moved\n{self.brain.tail()}")
        self.assertTrue(self.c.spin_until(lambda: clocks, 10), "no /clock")
        t0, c0 = time.monotonic(), clocks[-1].clock
        self.c.spin_until(lambda: False, 1.0)
        wall, c1 = time.monotonic() - t0, clocks[-1].clock
        sim = (c1.sec - c0.sec) + (c1.nanosec - c0.nanosec) * 1e-9
        self.assertGreater(sim, 0.5 * wall, f"sim {sim:.2f} s in {wall:.2f} s wall")
        self.assertLess(sim, 1.5 * wall + 0.2)
        self.brain.stop(signal.SIGINT)
        t_kill = time.monotonic()
        stopped = lambda: odoms and odoms[-1].twist.twist.linear.x == 0 and odoms[-1].twist.twist.angular.z == 0
        self.assertTrue(self.c.spin_until(stopped, 5), "wheels still turning")
        latency = time.monotonic() - t_kill
        print(f"\n  real time: {sim:.2f} s simulated in {wall:.2f} s; wheels stopped {latency:.2f} s after the brain exited (cmd_timeout 0.5 s)")
        # cmd_timeout (0.5 s) after the last command, which came at most one 0.1 s tick before
        # the brain exited; the wheels stop at the first tick past it.
        self.assertGreaterEqual(latency, 0.5 - 0.15)
        self.assertLessEqual(latency, 0.5 + 0.4)


def status_kb(pid, field):
    """A /proc/<pid>/status memory field (VmRSS, VmHWM) in kB."""
    with open(f"/proc/{pid}/status") as f:
        return next(int(l.split()[1]) for l in f if l.startswith(field + ":"))


class LockStepMemoryTest(Graph):
    """Lock-step training keeps the simulator's memory bounded by sample count: its only image
    and range readers (the brain's) are best effort, so RustDDS trims each reliable writer's
    history to its depth on write. With a reliable reader it keeps every image it sent in the
    last 6 s (14.4 kB each): that growth is what this test would see (docs/UPSTREAM.md)."""
    config_text = ("interval_episodes = 10\nmax_intervals = 3\nfrozen_episodes = 0\n"
                   "[sim.episode]\nmax_steps = 100\n")

    def test_sim_memory_does_not_follow_the_image_rate(self):
        from sim_py import orchestrator
        orch = orchestrator.Orchestrator(self.c.node, executor=self.c.executor)
        orch.wait_for_nodes(20)
        pid = self.sim.p.pid
        before = status_kb(pid, "VmRSS")
        t0 = time.monotonic()
        s = orchestrator.train(orch, orchestrator.load_config(self.config), 4, "ccs",
                               os.path.join(self.tmp, "out"), progress=False)
        wall = time.monotonic() - t0
        peak = status_kb(pid, "VmHWM")
        steps = s["run"]["steps"]
        # What a reliable reader would make RustDDS hold at the end: the last 6 s of images.
        held_kb = 14.4 * steps * min(1.0, 6.0 / wall)
        print(f"\n  lock-step memory: {steps} steps in {wall:.1f} s; simulator RSS {before / 1024:.1f} MB "
              f"before, peak {peak / 1024:.1f} MB (6 s of images would be {held_kb / 1024:.1f} MB)")
        self.assertGreaterEqual(steps, 1000, "too short a run to tell")
        self.assertLess(peak - before, 0.25 * held_kb,
                        "the simulator's memory grows with the images it sent")


class StandaloneSimTest(unittest.TestCase):
    """A real-time khepera_sim alone (no brain, no orchestrator): episodes follow each other
    (`episodes:=auto`, the default), so it publishes for as long as it runs."""

    def test_publishes_for_a_minute_and_more(self):
        d = fresh_domain()
        tmp = tempfile.mkdtemp(prefix="cfcs-ros-test-")
        sim = Proc("khepera_sim", ["--ros-args", "-p", "clock_mode:=real_time"], d, tmp)
        try:
            up(sim)
            c = Client(d)
            ranges, statuses = [], []
            c.node.create_subscription(Range, "/ir0", lambda m: ranges.append(time.monotonic()), reliable(50))
            c.node.create_subscription(EpisodeStatus, "/episode_status", statuses.append, reliable(50))
            self.assertTrue(c.spin_until(lambda: ranges, 20), sim.tail())
            t0 = time.monotonic()
            c.spin_until(lambda: False, 65.0)
            c.close()
        finally:
            rc, _ = sim.stop()
        window = [t for t in ranges if t >= t0]
        gaps = [b - a for a, b in zip(window, window[1:])]
        episodes = sorted({m.episode for m in statuses})
        print(f"\n  standalone real time: {len(window)} /ir0 in {window[-1] - t0:.1f} s, "
              f"largest gap {max(gaps):.2f} s, episodes {episodes[0]}..{episodes[-1]}")
        self.assertEqual(rc, 0)
        self.assertGreater(window[-1] - t0, 64.0, "stopped publishing")
        self.assertLess(max(gaps), 1.0, "a pause between episodes")
        # 150 steps of 0.1 s: an episode every 15 s, so at least four in 65 s.
        self.assertGreaterEqual(len(episodes), 4, episodes)
        self.assertEqual(episodes, list(range(episodes[0], episodes[-1] + 1)))


class MissingNodeTest(unittest.TestCase):
    def test_orchestrator_names_the_missing_node(self):
        d = fresh_domain()
        tmp = tempfile.mkdtemp(prefix="cfcs-ros-test-")
        sim = Proc("khepera_sim", [], d, tmp)
        try:
            r = subprocess.run([sys.executable, os.path.join(ROOT, "sim_py", "orchestrator.py"),
                                "--wait", "4", "--out", tmp], env=node_env(d),
                               capture_output=True, text=True, timeout=60)
        finally:
            sim.stop()
        self.assertEqual(r.returncode, 3, r.stderr)
        self.assertIn("cfcs_brain", r.stderr)

    def test_brain_without_rules_refuses_learning_off(self):
        r = subprocess.run([os.path.join(BIN, "cfcs_brain"), "--ros-args", "-p", "learning:=false"],
                           env=node_env(fresh_domain()), capture_output=True, text=True, timeout=30)
        self.assertEqual(r.returncode, 1)
        self.assertIn("no state_file", r.stderr)

    def test_bad_arguments_exit_2_with_usage(self):
        r = subprocess.run([os.path.join(BIN, "khepera_sim"), "--ros-args", "-p", "oops"],
                           capture_output=True, text=True, timeout=30)
        self.assertEqual(r.returncode, 2)
        self.assertIn("NAME:=VALUE", r.stderr)


if __name__ == "__main__":
    unittest.main()
