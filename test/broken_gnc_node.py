#!/usr/bin/env python3
"""Deliberately broken GNCs for the conformance and graph fault tests (test-only, never installed).

The ROS parameter ``mode`` picks the fault; from sim time ``fault_at_s`` on (default 0.3 s,
inside the thruster window of near-tip) the node:

- ``wrong-sign`` (default): the paper law fed the negated attitude and rate, so its torque
  pushes the lander further from level, from the start (`gnc_conformance` must fail it with
  'wrong sign of response to a known attitude error');
- ``silent``: stops answering (the process stays up);
- ``crash``: exits at once with code 3 (``os._exit``: no clean-up, as a crash);
- ``nan`` / ``inf`` / ``negative`` / ``huge``: answers every Imu on time, but with NaN, +inf,
  -50 N or 1e7 N on every thruster;
- ``deaf-first``: never sees the first Imu it is sent (``fault_at_s`` unused), as when its reader
  matches the dynamics' writer a moment after the dynamics' writer matched it (DDS discovery on
  a loaded machine); answers every later one as gnc_node does.
"""

from __future__ import annotations

import os
import sys

import numpy as np
import rclpy
from rclpy.executors import ExternalShutdownException

from mars_lander_gnc.law import PaperAttitudeLaw
from mars_lander_sim.ros.nodes.gnc_node import GncNode

MODES = ("wrong-sign", "silent", "crash", "nan", "inf", "negative", "huge", "deaf-first")
VALUES = {"nan": float("nan"), "inf": float("inf"), "negative": -50.0, "huge": 1.0e7}
CRASH_CODE = 3


class _WrongSignLaw(PaperAttitudeLaw):
    def __call__(self, t, attitude, rates, active):  # type: ignore[no-untyped-def]
        return super().__call__(t, -np.asarray(attitude), -np.asarray(rates), active)


class BrokenGnc(GncNode):
    """gnc_node with a fault (``mode``) from ``fault_at_s`` of sim time on."""

    def __init__(self) -> None:
        super().__init__()
        from rcl_interfaces.msg import ParameterDescriptor

        mode = self.declare_parameter("mode", "wrong-sign", ParameterDescriptor(dynamic_typing=True)).value
        # a params file turns 'nan' and 'inf' into doubles, even quoted (rcl's YAML parser)
        self.mode = {"nan": "nan", "inf": "inf"}.get(str(mode).lower(), str(mode))
        self.fault_at_ns = int(round(float(self.declare_parameter("fault_at_s", 0.3).value) * 1e9))
        if self.mode not in MODES:
            raise SystemExit(f"broken_gnc_node: mode must be one of {MODES}, not {self.mode!r}")
        if self.mode == "wrong-sign":
            self.core.law = _WrongSignLaw(self.core.law.gains)
        elif self.mode in VALUES:
            compute, value = self.core.compute, VALUES[self.mode]

            def bad(t, q, w, active):  # type: ignore[no-untyped-def]
                out = compute(t, q, w, active)
                return [value] * 10 if t * 1e9 >= self.fault_at_ns - 1 else out

            self.core.compute = bad
        self.get_logger().info(f"broken GNC: mode {self.mode} from t={self.fault_at_ns * 1e-9:g} s")

    def _on_set_parameters(self, params):  # type: ignore[no-untyped-def]
        from rcl_interfaces.msg import SetParametersResult

        if all(p.name in ("mode", "fault_at_s") for p in params):  # declared here, after the base
            return SetParametersResult(successful=True)
        return super()._on_set_parameters(params)

    def _on_imu(self, msg) -> None:  # type: ignore[no-untyped-def]
        t_ns = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
        if self.mode == "deaf-first" and not getattr(self, "_heard", False):
            self._heard = True  # lost on the wire: nothing answered
            return
        if t_ns >= self.fault_at_ns and self.mode == "silent":
            return
        if t_ns >= self.fault_at_ns and self.mode == "crash":
            self.get_logger().error(f"crashing at t={t_ns * 1e-9:.3f} s (exit {CRASH_CODE})")
            os._exit(CRASH_CODE)
        super()._on_imu(msg)


def main() -> int:
    rclpy.init()
    node = None
    try:
        node = BrokenGnc()
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())
