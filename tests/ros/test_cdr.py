"""The CDR bytes of every Rust wire type equal rclpy's: each sample printed by the Rust example
`cdr_samples` deserialises in rclpy to the same values and serialises back to the same bytes."""

import json
import math
import os
import subprocess
import unittest
from importlib import import_module

from graph import BIN, ROOT
from rclpy.serialization import deserialize_message, serialize_message

HEADER = bytes([0, 1, 0, 0])  # CDR little-endian encapsulation


def ros_class(name):
    pkg, kind, typ = name.split("/")
    if kind == "srv":
        srv, part = typ.rsplit("_", 1)
        return getattr(getattr(import_module(f"{pkg}.srv"), srv), part)
    return getattr(import_module(f"{pkg}.msg"), typ)


def to_plain(m):
    if hasattr(m, "get_fields_and_field_types"):
        return {k: to_plain(getattr(m, k)) for k in m.get_fields_and_field_types()}
    if isinstance(m, (bytes, bytearray)):
        return list(m)
    if hasattr(m, "tolist"):
        return m.tolist()
    if isinstance(m, (list, tuple)):
        return [to_plain(x) for x in m]
    return m


class CdrTest(unittest.TestCase):
    def assert_same(self, py, rust, path):
        if isinstance(rust, dict):
            self.assertEqual(set(py), set(rust), f"{path}: field names")
            for k in rust:
                self.assert_same(py[k], rust[k], f"{path}.{k}")
        elif isinstance(rust, list):
            self.assertEqual(len(py), len(rust), path)
            for i, (a, b) in enumerate(zip(py, rust)):
                self.assert_same(a, b, f"{path}[{i}]")
        elif isinstance(rust, int) and isinstance(py, list) and len(py) == 1:
            self.assertEqual(py[0], rust, f"{path} (byte)")
        elif isinstance(rust, float) or isinstance(py, float):
            self.assertTrue(math.isclose(py, rust, rel_tol=1e-6, abs_tol=1e-30), f"{path}: {py} vs {rust}")
        else:
            self.assertEqual(py, rust, path)

    def test_every_type_matches_rclpy(self):
        exe = os.path.join(BIN, "examples", "cdr_samples")
        if not os.path.exists(exe):
            subprocess.run(["cargo", "build", "-q", "-p", "cfcs-ros", "--example", "cdr_samples"],
                           cwd=ROOT, check=True)
        out = subprocess.run([exe], capture_output=True, text=True, check=True).stdout
        lines = [json.loads(x) for x in out.splitlines()]
        self.assertGreaterEqual(len(lines), 17)
        for s in lines:
            with self.subTest(type=s["type"]):
                cls = ros_class(s["type"])
                data = bytes.fromhex(s["cdr"])
                msg = deserialize_message(HEADER + data, cls)
                self.assert_same(to_plain(msg), s["value"], s["type"])
                back = serialize_message(msg)[4:]
                # Fast DDS pads a payload to a multiple of 4 (RTPS payload padding).
                self.assertIn(len(back) - len(data), (0, 1, 2, 3), f"{s['type']}: lengths differ")
                self.assertEqual(len(back) % 4 if len(back) != len(data) else 0, 0)
                back = back[:len(data)]
                # CDR leaves padding bytes unspecified: Fast DDS sends whatever memory held,
                # ros2-client zeros. Every other byte must be identical.
                diff = [i for i, (a, b) in enumerate(zip(back, data)) if a != b]
                self.assertTrue(all(data[i] == 0 and self.is_padding(msg, i) for i in diff),
                                f"{s['type']}: bytes differ at {diff}")

    def is_padding(self, msg, i):
        """Whether byte `i` lies in padding: zeroing it in rclpy's bytes changes no value."""
        raw = bytearray(serialize_message(msg))
        raw[4 + i] = 0xA5
        return to_plain(deserialize_message(bytes(raw), type(msg))) == to_plain(msg)


if __name__ == "__main__":
    unittest.main()
