"""MCAP recordings read back with an independent reader (mcap-ros2-support from PyPI, which
decodes with the schemas in the file): `cfcs train --record`, and the recording of a run over
DDS (`cfcs_launch.py --record`). Every decoded message is checked against what the run did."""

import csv
import json
import math
import os
import subprocess
import sys
import tempfile
import unittest
from collections import Counter, defaultdict

from mcap.reader import make_reader
from mcap_ros2.reader import read_ros2_messages

from graph import BIN, LEARNING, ROOT, fresh_domain, node_env, write_config

TOPICS = {f"/ir{i}" for i in range(8)} | {"/camera/image_raw", "/cmd_vel", "/odom", "/clock",
                                          "/cfcs/rules", "/episode_status"}
RULES_PERIOD = 100  # the brain's default


def read(path):
    """(messages by topic, schema names by topic, the summary's compression per chunk)."""
    by_topic = defaultdict(list)
    for m in read_ros2_messages(path):
        by_topic[m.channel.topic].append(m)
    with open(path, "rb") as f:
        r = make_reader(f)
        summary = r.get_summary()
        header = r.get_header()
    schemas = {c.topic: summary.schemas[c.schema_id].name for c in summary.channels.values()}
    encodings = {c.topic: c.message_encoding for c in summary.channels.values()}
    chunks = {c.compression for c in summary.chunk_indexes}
    return by_topic, schemas, encodings, chunks, header.profile


def raw(path):
    """The undecoded message bytes of a file, by topic, in the order written."""
    out = defaultdict(list)
    with open(path, "rb") as f:
        for _, channel, message in make_reader(f).iter_messages(log_time_order=False):
            out[channel.topic].append(message.data)
    return out


class RecordingChecks:
    def check(self, path, out, exact_cadence=True):
        by_topic, schemas, encodings, chunks, profile = read(path)
        with open(os.path.join(out, "episodes.csv")) as f:
            episodes = list(csv.DictReader(f))
        steps = sum(int(e["steps"]) for e in episodes)
        n = len(episodes)
        self.assertEqual(profile, "ros2")
        self.assertEqual(set(by_topic), TOPICS)
        self.assertEqual(set(encodings.values()), {"cdr"})
        self.assertEqual(chunks, {"zstd"})
        self.assertEqual(schemas["/ir0"], "sensor_msgs/msg/Range")
        self.assertEqual(schemas["/cfcs/rules"], "cfcs_msgs/msg/RuleBase")
        self.assertEqual(schemas["/odom"], "nav_msgs/msg/Odometry")
        self.assertEqual(schemas["/clock"], "rosgraph_msgs/msg/Clock")
        counts = Counter({t: len(m) for t, m in by_topic.items()})
        # One perception and one command per step; the clock and pose also at each end.
        for t in [f"/ir{i}" for i in range(8)] + ["/camera/image_raw", "/cmd_vel"]:
            self.assertEqual(counts[t], steps, t)
        self.assertEqual(counts["/clock"], steps + n)
        self.assertEqual(counts["/odom"], steps + n)
        self.assertEqual(counts["/episode_status"], 2 * n, "a start and an end per episode")
        if exact_cadence:
            self.assertEqual(counts["/cfcs/rules"], steps // RULES_PERIOD + n)
        # Episodes: each end status is the CSV's row.
        ends = [m.ros_msg for m in by_topic["/episode_status"] if m.ros_msg.outcome != 0]
        self.assertEqual(len(ends), n)
        for st, row in zip(ends, episodes):
            self.assertEqual(st.episode, int(row["episode"]))
            self.assertEqual(st.steps, int(row["steps"]))
            self.assertEqual(st.outcome == 1, row["success"] == "true")
            self.assertAlmostEqual(st.reward, float(row["reward"]), places=6)
            self.assertEqual(st.header.frame_id, "odom")
        # Ranges: REP 117 infrared, each within its limits or +/-Inf.
        for i in range(8):
            for m in by_topic[f"/ir{i}"][:200]:
                r = m.ros_msg
                self.assertEqual((r.radiation_type, r.header.frame_id), (1, f"ir{i}"))
                self.assertAlmostEqual(r.max_range, 0.05, places=6)
                self.assertTrue(math.isinf(r.range) or r.min_range <= r.range <= r.max_range, r.range)
        near = [m.ros_msg.range for i in range(8) for m in by_topic[f"/ir{i}"] if not math.isinf(m.ros_msg.range)]
        self.assertTrue(near, "the robot never came near a wall")
        # Images: the paper's camera.
        img = by_topic["/camera/image_raw"][-1].ros_msg
        self.assertEqual((img.width, img.height, img.encoding, img.step, len(img.data)),
                         (80, 60, "rgb8", 240, 14400))
        # Log times are simulated time: the clock message's own value.
        for m in by_topic["/clock"]:
            c = m.ros_msg.clock
            self.assertEqual(m.log_time_ns, c.sec * 10**9 + c.nanosec)
        self.assertEqual(by_topic["/clock"][0].log_time_ns, 100_000_000, "one step at launch")
        self.assertEqual(by_topic["/clock"][-1].log_time_ns, (steps + 1) * 100_000_000)
        # The last rule base (at the last episode's end) is the saved one, and its fired
        # rule is one of its rules.
        last = by_topic["/cfcs/rules"][-1].ros_msg
        with open(os.path.join(out, "rules.json")) as f:
            saved = json.load(f)["rules"]
        self.assertEqual(len(last.rules), len(saved))
        for r, s in zip(last.rules, saved):
            self.assertAlmostEqual(r.strength, s["strength"], delta=1e-9 * max(1.0, abs(s["strength"])))
            self.assertEqual(r.activations, s["activations"])
            self.assertAlmostEqual(r.left, s["action"]["left"], places=6)
        self.assertTrue(0 <= last.fired_rule < len(last.rules), last.fired_rule)
        self.assertEqual(last.step, steps)
        self.assertEqual(last.episode, n)
        # Commands: a twist per decision, planar.
        for m in by_topic["/cmd_vel"][:100]:
            t = m.ros_msg
            self.assertEqual((t.linear.y, t.linear.z, t.angular.x, t.angular.y), (0, 0, 0, 0))
        return steps, os.path.getsize(path)


def record_in_process(config, out, path):
    """`cfcs train --record` of the LEARNING run (seed 3); its stdout."""
    r = subprocess.run([os.path.join(BIN, "cfcs"), "train", "--config", config, "--seed", "3",
                        "--out", out, "--record", path], capture_output=True, text=True, timeout=300)
    if r.returncode != 0:
        raise RuntimeError(r.stderr)
    return r.stdout


class InProcessRecordTest(unittest.TestCase, RecordingChecks):
    def test_cfcs_train_record_reads_back_with_mcap_ros2(self):
        tmp = tempfile.mkdtemp(prefix="cfcs-record-")
        out, path = os.path.join(tmp, "run"), os.path.join(tmp, "run.mcap")
        self.assertIn("recorded", record_in_process(write_config(tmp, LEARNING), out, path))
        steps, size = self.check(path, out)
        print(f"\n  in process: {steps} steps, {size / 1e6:.2f} MB, {size / 1e3 / steps:.2f} MB per 1,000 steps")


class DdsRecordTest(unittest.TestCase, RecordingChecks):
    def test_launch_record_reads_back_and_equals_the_in_process_recording(self):
        tmp = tempfile.mkdtemp(prefix="cfcs-record-dds-")
        config = write_config(tmp, LEARNING)
        out = os.path.join(tmp, "ros")
        path = os.path.join(tmp, "ros.mcap")
        r = subprocess.run([sys.executable, os.path.join(ROOT, "sim_py", "cfcs_launch.py"), "--bin-dir", BIN,
                            "--config", config, "--seed", "3", "--out", out, "--record", path,
                            "--no-figures"], env=node_env(fresh_domain()), capture_output=True,
                           text=True, timeout=600)
        self.assertEqual(r.returncode, 0, r.stderr[-3000:])
        # The orchestrator saves the learner state; its rules in the shape of rules.json.
        with open(os.path.join(out, "learner_state.json")) as f:
            state = json.load(f)
        rules = [{"strength": x["strength"], "activations": x["stats"]["activations"],
                  "action": x["action"]} for x in state["rules"]["rules"]]
        with open(os.path.join(out, "rules.json"), "w") as f:
            json.dump({"rules": rules}, f)
        steps, size = self.check(path, out)
        # Message for message what the in-process recording of the same run holds.
        ref = os.path.join(tmp, "inproc.mcap")
        record_in_process(config, os.path.join(tmp, "inproc"), ref)
        a, b = raw(path), raw(ref)
        for topic in sorted(TOPICS):
            self.assertEqual(len(a[topic]), len(b[topic]), topic)
            same = sum(x == y for x, y in zip(a[topic], b[topic]))
            self.assertEqual(same, len(b[topic]), f"{topic}: {len(b[topic]) - same} messages differ")
        print(f"\n  over DDS: {steps} steps, {size / 1e6:.2f} MB, every message equal to the in-process recording")


if __name__ == "__main__":
    unittest.main()
