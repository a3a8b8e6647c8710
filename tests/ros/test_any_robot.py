"""The brain against a robot that is not our simulator: a test robot in rclpy speaking the
webots_ros2 conventions (per-sensor Range topics /Khepera/ds0..ds7 with "nothing seen" as a
range just above max_range, a 64x48 bgra8 camera on /Khepera/camera/image_color, TwistStamped
on /Khepera/cmd_vel). The brain drives it, its commands follow what the robot senses, it stops
the wheels when the sensors go silent and resumes when they return."""

import os
import tempfile
import time
import unittest

from graph import Client, Proc, fresh_domain, up

from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import TwistStamped
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import Image, Range

QOS = QoSProfile(depth=5, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.VOLATILE)


class WebotsKhepera:
    """Publishes the eight sensors and the camera at 10 Hz; `scene` picks what it senses."""

    def __init__(self, node):
        self.node = node
        self.ranges = [node.create_publisher(Range, f"/Khepera/ds{i}", QOS) for i in range(8)]
        self.camera = node.create_publisher(Image, "/Khepera/camera/image_color", QOS)
        self.commands = []
        node.create_subscription(TwistStamped, "/Khepera/cmd_vel",
                                 lambda m: self.commands.append((self.scene, m)), QOS)
        self.scene = "open"
        self.silent = False
        node.create_timer(0.1, self.tick)

    def tick(self):
        if self.silent:
            return
        stamp = self.node.get_clock().now().to_msg()
        wall = self.scene == "wall"
        for i, p in enumerate(self.ranges):
            near = wall and i in (2, 3)
            # webots_ros2 never sends +Inf: nothing seen is 0.05 with max_range 0.0495.
            p.publish(Range(header=self._header(stamp, f"ds{i}"), radiation_type=Range.INFRARED,
                            field_of_view=1.5708, min_range=0.0, max_range=0.0495,
                            range=0.005 if near else 0.05))
        # Open: a bright yellow light on dark ground; wall: a grey wall filling the view.
        w, h = 64, 48
        if wall:
            px = bytes([128, 128, 128, 255]) * (w * h)
        else:
            row = b"".join(bytes([0, 230, 255, 255]) if 24 <= x < 40 else bytes([20, 20, 20, 255]) for x in range(w))
            px = row * h
        self.camera.publish(Image(header=self._header(stamp, "camera"), height=h, width=w,
                                  encoding="bgra8", is_bigendian=0, step=w * 4, data=px))

    @staticmethod
    def _header(stamp, frame):
        from std_msgs.msg import Header
        return Header(stamp=stamp, frame_id=frame)


class AnyRobotTest(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        cls.domain = fresh_domain()
        cls.tmp = tempfile.mkdtemp(prefix="cfcs-ros-test-")
        cls.brain = Proc("cfcs_brain", ["--ros-args", "-p", "profile:=webots", "-p", "seed:=3",
                                        "-p", "diagnostics_period:=0.2"], cls.domain, cls.tmp)
        up(cls.brain)
        cls.c = Client(cls.domain)
        cls.robot = WebotsKhepera(cls.c.node)

    @classmethod
    def tearDownClass(cls):
        cls.brain.stop()
        cls.c.close()

    def test_brain_drives_a_webots_robot(self):
        r, c = self.robot, self.c
        diags = []
        c.node.create_subscription(DiagnosticArray, "/diagnostics", diags.append, QOS)
        self.assertTrue(c.spin_until(lambda: len(r.commands) >= 10, 30),
                        f"no TwistStamped commands\n{self.brain.tail()}")
        # Commands follow what the robot senses.
        for scene in ("wall", "open", "wall"):
            r.scene, n0 = scene, len(r.commands)
            c.spin_until(lambda: len(r.commands) >= n0 + 15, 10)
        seen = {}
        for scene, m in r.commands[10:]:
            seen.setdefault(scene, set()).add((round(m.twist.linear.x, 6), round(m.twist.angular.z, 6)))
        self.assertEqual(set(seen), {"wall", "open"})
        self.assertNotEqual(seen["wall"], seen["open"], "the same commands whatever the robot senses")
        self.assertTrue(all(m.header.frame_id == "base_link" for _, m in r.commands))
        # No input refused: bgra8 at 64x48, ranges above max_range are "nothing".
        self.assertTrue(c.spin_until(lambda: diags, 5))
        kv = {k.key: k.value for k in diags[-1].status[0].values}
        self.assertEqual(kv["rejected_inputs"], "0", kv)
        # Sensors go silent: the brain stops the wheels and reports stale sensors.
        r.silent, t0, n0 = True, time.monotonic(), len(r.commands)
        stopped = lambda: any(m.twist.linear.x == 0 and m.twist.angular.z == 0 for _, m in r.commands[n0:])
        self.assertTrue(c.spin_until(stopped, 5), "no stop command")
        stop_latency = time.monotonic() - t0
        # sensor_timeout (1 s) after the last perception (at most one 10 Hz tick before t0),
        # found by the watchdog: neither early nor late.
        self.assertGreaterEqual(stop_latency, 1.0 - 0.15)
        self.assertLessEqual(stop_latency, 1.0 + 0.4)
        stale = lambda: any(k.key == "sensors_stale" and k.value == "true" for d in diags[-3:] for k in d.status[0].values)
        self.assertTrue(c.spin_until(stale, 5), "stale sensors not reported")
        n1 = len(r.commands)
        c.spin_until(lambda: False, 1.0)
        self.assertEqual(len(r.commands), n1, "no motion published while the sensors are silent")
        # Data returns: the brain decides again.
        r.silent, t1 = False, time.monotonic()
        self.assertTrue(c.spin_until(lambda: len(r.commands) > n1 + 3, 10), "did not resume")
        resume = time.monotonic() - t1
        print(f"\n  webots robot: {len(r.commands)} commands; stop {stop_latency:.2f} s after the sensors went "
              f"silent (sensor_timeout 1 s), resumed {resume:.2f} s after they returned")


if __name__ == "__main__":
    unittest.main()
