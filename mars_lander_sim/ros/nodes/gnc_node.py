"""`gnc_node`: the paper's attitude law (Eq. 3-4, Table 2) as a ROS 2 node (docs/icd.md).

Subscribes /lander/imu (sensor_msgs/Imu) and /lander/phase (mars_lander_msgs/PhaseEvent),
publishes /gnc/thrust_cmd (mars_lander_msgs/ThrusterCommand), one per Imu, stamped as the Imu.
Parameters: the fields of config/gnc.yaml (a_nm_per_deg, ..., window_s, control_rate_hz);
the gains and thrust limits and arms may change at run time, window_s and control_rate_hz not.
"""

from __future__ import annotations

import sys
from typing import Any

from mars_lander_sim.ros.nodes.common import spin_loop, spin_node

from mars_lander_sim.ros.nodes.gnc_base_node import GncNodeBase
from mars_lander_gnc.law import PaperAttitudeLaw, gains_from_mapping, load_gnc_config
from mars_lander_gnc.runtime import PaperImuCore

RUNTIME_FIELDS = frozenset({"a_nm_per_deg", "b_nm_per_deg", "k1_nms_per_deg", "k2_nms_per_deg",
                            "f_m1_n", "f_m2_n", "l1_m", "l2_m"})


class GncNode(GncNodeBase):
    """The paper GNC: `PaperAttitudeLaw` behind the Imu/PhaseEvent/ThrusterCommand contract."""

    def __init__(self, **topics: Any) -> None:
        super().__init__("gnc_node", load_gnc_config(), lambda cfg: PaperImuCore(PaperAttitudeLaw(cfg)),
                         gains_from_mapping, RUNTIME_FIELDS, **topics)


def main(args: list[str] | None = None) -> int:
    """Entry point: the shared Jazzy node main (init, spin, clean shutdown, one-line errors)."""
    return spin_node(GncNode, "gnc_node", args, run=spin_loop)


if __name__ == "__main__":
    sys.exit(main())
