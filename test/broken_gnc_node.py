#!/usr/bin/env python3
"""A deliberately broken GNC for the conformance tests: the paper law with the wrong sign.

It answers every Imu on time, stamped correctly, within the thrust limits and only inside the
window, but feeds Eq. 3-4 the negated attitude and rate, so its torque pushes the lander further
from level. `gnc_conformance` must fail it with 'wrong sign of response to a known attitude error'.
Test-only: never installed, no parameter of the real nodes can do this.
"""

from __future__ import annotations

import sys

import numpy as np
import rclpy
from rclpy.executors import ExternalShutdownException

from mars_lander_sim.ros.nodes.gnc_node import GncNode
from mars_lander_gnc.law import PaperAttitudeLaw


class _WrongSignLaw(PaperAttitudeLaw):
    def __call__(self, t, attitude, rates, active):  # type: ignore[no-untyped-def]
        return super().__call__(t, -np.asarray(attitude), -np.asarray(rates), active)


def main() -> int:
    rclpy.init()
    node = None
    try:
        node = GncNode()
        node.core.law = _WrongSignLaw(node.core.law.gains)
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
