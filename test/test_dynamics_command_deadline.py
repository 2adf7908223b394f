"""dynamics_node's wait for a GNC command (DynamicsNode.command): a command already waiting in the
queue when the deadline is checked is taken, never counted as missed, also when the dynamics
process itself was descheduled past the deadline before it took it (a loaded machine: the CI failure of session 11's try, where a
NaN-answering GNC got one 'missed' period with a 0.3 s timeout).

The method runs on a stand-in object whose ``_poll`` models the descheduled process: a waiting
poll returns after the deadline without taking anything, the answer then sits in the queue. It
runs in a spawned interpreter (the module imports rclpy; never fork after rclpy)."""
from __future__ import annotations

import subprocess
import sys
import textwrap

import pytest

pytestmark = pytest.mark.ros

CODE = textwrap.dedent("""
    import time
    from types import SimpleNamespace
    import numpy as np
    from mars_lander_sim.ros.nodes.dynamics_node import DynamicsNode

    def stand_in(answer_in_queue):
        me = SimpleNamespace(expect=True, consecutive=0, lost_after=5, timeout_s=0.05, cmds={},
                             limits=np.full(10, 500.0))
        queue = {}
        def poll(timeout_s):
            if timeout_s > 0.0:               # the wait returns empty, then no CPU for 0.2 s
                time.sleep(timeout_s + 0.2)
                if answer_in_queue:
                    queue[7] = np.zeros(10)   # the GNC answered meanwhile: it waits in the queue
                return
            me.cmds.update(queue)             # a non-blocking take gets what has arrived
            queue.clear()
        me._poll = poll
        return me

    thr, kind, why = DynamicsNode.command(stand_in(True), 7)
    assert kind == "" and thr is not None and not thr.any(), (kind, why)
    thr, kind, why = DynamicsNode.command(stand_in(False), 7)
    assert thr is None and kind == "missed" and "no command within 0.05 s" in why, (kind, why)
    print("ok")
""")


def test_a_command_that_arrived_before_the_deadline_is_not_missed(ros_env: dict[str, str]) -> None:
    out = subprocess.run([sys.executable, "-c", CODE], env=ros_env, capture_output=True, text=True, timeout=120)
    assert out.returncode == 0 and out.stdout.strip().endswith("ok"), out.stderr[-2000:]
