"""ros2 launch mars_lander landing.launch.py [case:=NAME] [t_end:=S] [gnc:=EXE] [record:=DIR] ...

One landing as the node graph on a real ROS 2 Jazzy install: dynamics_node, a GNC executable
(gnc_node by default), terrain_node (terrain:=generated) and recorder (record:=DIR), with the
same parameters as `mars-lander graph` (both call `node_specs`, built on
mars_lander_sim.ros.graph). The launch ends when the recorder has closed the bag (or, without
recording, when the dynamics node exits). ros2launch is not installable from PyPI, so here
`mars-lander graph` runs the same processes; test/test_graph_launch.py checks both agree.
"""
from __future__ import annotations

from typing import Any

ARGS: dict[str, tuple[str, str]] = {
    "case": ("near-tip", "named case of config/cases.yaml"),
    "t_end": ("0.0", "end of the run, s (0: config sim.t_end)"),
    "thrusters": ("auto", "attitude thrusters: auto, on, off"),
    "gnc": ("gnc_node", "GNC executable of mars_lander ('none': no GNC)"),
    "record": ("", "bag directory to record to ('' = no recorder)"),
    "terrain": ("plane", "plane (the case's slope) or generated (terrain_node)"),
    "terrain_seed": ("0", "seed of the generated terrain"),
    "terrain_preset": ("paper-lunar", "terrain preset"),
    "timeout_policy": ("zero", "dynamics policy for a missing command: zero, hold, abort"),
}


def node_specs(values: dict[str, str]) -> list[Any]:
    """The NodeSpecs (name, executable, parameters) for launch-argument values (strings)."""
    import json
    from pathlib import Path

    from mars_lander_sim.ros.graph import dynamics_params, landing_nodes, resolve_landing

    v = {k: values.get(k, d) for k, (d, _) in ARGS.items()}
    generated = v["terrain"] == "generated"
    landing = resolve_landing(v["case"], thrusters=v["thrusters"], t_end=float(v["t_end"]),
                              site=(25.0, 25.0) if generated else (0.0, 0.0))
    terrain = None
    if generated:
        c = landing.conditions
        terrain = {"seed": int(v["terrain_seed"]), "preset": v["terrain_preset"],
                   "slope_deg": c.alpha_s_deg, "slope_azimuth_deg": c.beta_s_deg}
    nodes = landing_nodes(dynamics_params(landing, timeout_policy=v["timeout_policy"]),
                          gnc=None if v["gnc"] == "none" else v["gnc"], terrain_params=terrain,
                          bag=Path(v["record"]) if v["record"] else None)
    for spec in nodes:
        if spec.name == "recorder":
            spec.params["custom_data"] = json.dumps(landing.custom_data())
    return nodes


def generate_launch_description():  # noqa: ANN201 - launch API
    from launch import LaunchDescription
    from launch.actions import DeclareLaunchArgument, EmitEvent, OpaqueFunction, RegisterEventHandler
    from launch.event_handlers import OnProcessExit
    from launch.events import Shutdown
    from launch.substitutions import LaunchConfiguration
    from launch_ros.actions import Node

    def setup(context, *args, **kwargs):  # noqa: ANN001, ANN202
        values = {k: LaunchConfiguration(k).perform(context) for k in ARGS}
        actions = []
        nodes = {}
        for spec in node_specs(values):
            nodes[spec.name] = Node(package="mars_lander", executable=spec.exe, name=None,
                                    parameters=[spec.params], output="screen")
            actions.append(nodes[spec.name])
        last = nodes.get("recorder") or nodes["dynamics_node"]
        actions.append(RegisterEventHandler(OnProcessExit(
            target_action=last, on_exit=[EmitEvent(event=Shutdown(reason="landing ended"))])))
        return actions

    return LaunchDescription(
        [DeclareLaunchArgument(k, default_value=d, description=h) for k, (d, h) in ARGS.items()]
        + [OpaqueFunction(function=setup)])
