"""`flight_gnc_node`: the flight-like GNC (mars_lander_gnc.flight) as a ROS 2 node (docs/icd.md).

Same contract as gnc_node: /lander/imu + /lander/phase in, one /gnc/thrust_cmd per Imu out,
stamped as the Imu. The fixed-rate loop (control_rate_hz, default 50 Hz) holds its last
duty-cycle-averaged command between ticks. Parameters: the fields of config/flight_gnc.yaml;
none may change at run time (the loop and valve timing are configured at start).
"""

from __future__ import annotations

import sys
from typing import Any

import scipy.spatial.transform  # noqa: F401  (the flight law's attitude error needs it on every Imu: loaded at start, not
# on the first Imu, whose reply would otherwise be ~0.5 s late: test_conformance_ros)
from mars_lander_sim.ros.nodes.common import spin_loop, spin_node

from mars_lander_gnc.flight import FlightGnc, flight_config_from_mapping, load_flight_config
from mars_lander_sim.ros.nodes.gnc_base_node import GncNodeBase
from mars_lander_gnc.runtime import FlightImuCore


class FlightGncNode(GncNodeBase):
    """The flight-like GNC behind the Imu/PhaseEvent/ThrusterCommand contract."""

    def __init__(self, **topics: Any) -> None:
        super().__init__("flight_gnc_node", load_flight_config(), lambda cfg: FlightImuCore(FlightGnc(cfg)),
                         flight_config_from_mapping, frozenset(), **topics)


def main(args: list[str] | None = None) -> int:
    """Entry point: the shared Jazzy node main (init, spin, clean shutdown, one-line errors)."""
    return spin_node(FlightGncNode, "flight_gnc_node", args, run=spin_loop)


if __name__ == "__main__":
    sys.exit(main())
