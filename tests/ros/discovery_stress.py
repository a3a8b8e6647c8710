#!/usr/bin/env python3
"""Starts many fresh graphs (khepera_sim + cfcs_brain + an rclpy client, each on its own domain)
one after another and reports how long the client took to see both services and to get the
first `reset_episode` reply. Not part of the test suite: a tool for discovery problems.

    cd tests/ros && CFCS_BIN_DIR=../../target/debug ../../.venv/bin/python discovery_stress.py
    ... discovery_stress.py --graphs 200 --together

(localhost-only discovery, domains 1-100 in turn; run it inside `unshare -rn` with `ip link set
lo up multicast on` to keep it off the network entirely.)

`--together` creates the client at the same instant as the nodes, the order that now and then
left Fast DDS and RustDDS without each other's endpoints (see graph.up).
"""

import argparse
import os
import statistics
import sys
import tempfile
import time

from graph import Client, Proc, up, write_config

from cfcs_msgs.srv import EndEpisode, ResetEpisode


def one_graph(d, together, wait):
    """(seconds to both services or None, seconds to the first reply or None) on domain `d`."""
    tmp = tempfile.mkdtemp(prefix="cfcs-discovery-")
    cfg = write_config(tmp)
    sim = Proc("khepera_sim", ["--ros-args", "-p", f"config_file:={cfg}"], d, tmp)
    brain = Proc("cfcs_brain", ["--ros-args", "-p", f"config_file:={cfg}"], d, tmp)
    if not together:
        up(sim, brain)
    c = Client(d)
    try:
        reset = c.node.create_client(ResetEpisode, "/reset_episode")
        end = c.node.create_client(EndEpisode, "/cfcs/end_episode")
        t0 = time.monotonic()
        if not (reset.wait_for_service(timeout_sec=wait) and end.wait_for_service(timeout_sec=wait)):
            return None, None
        seen = time.monotonic() - t0
        fut = reset.call_async(ResetEpisode.Request(run_seed=1, episode=1))
        c.spin_until(fut.done, wait)
        return seen, (time.monotonic() - t0) if fut.done() else None
    finally:
        sim.stop()
        brain.stop()
        c.close()


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--graphs", type=int, default=50)
    ap.add_argument("--together", action="store_true",
                    help="create the rclpy client with the nodes instead of once they are up")
    ap.add_argument("--wait", type=float, default=10.0, help="seconds to wait for services and reply")
    a = ap.parse_args(argv)
    seen, replied, missing, lost = [], [], 0, 0
    for i in range(a.graphs):
        # Domains above ~100 would put DDS ports in the ephemeral range; the last graph is gone.
        s, r = one_graph(1 + i % 100, a.together, a.wait)
        if s is None:
            missing += 1
        elif r is None:
            lost += 1
        else:
            seen.append(s)
            replied.append(r)
        print(f"graph {i + 1}: services {s if s is None else round(s, 2)} s, "
              f"reply {r if r is None else round(r, 2)} s", flush=True)
    print(f"\n{a.graphs} graphs ({'client with the nodes' if a.together else 'client after the nodes are up'}): "
          f"{missing} never saw both services in {a.wait:.0f} s, {lost} lost the first reply")
    if replied:
        print(f"services seen: median {statistics.median(seen):.2f} s, max {max(seen):.2f} s; "
              f"first reply: median {statistics.median(replied):.2f} s, max {max(replied):.2f} s, "
              f"{sum(r > 1.0 for r in replied)} over 1 s")
    return 1 if missing or lost else 0


if __name__ == "__main__":
    sys.exit(main())
