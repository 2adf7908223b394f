"""ros2 launch mars_lander landing.launch.py [case:=NAME] [t_end:=S] [gnc:=EXE] [record:=DIR] ...

One landing as the node graph on a real ROS 2 Jazzy install: dynamics_node, a GNC executable
(gnc_node by default), terrain_node (terrain:=generated) and recorder (record:=DIR), with the
same parameters as `mars-lander graph` (both build a LandingSpec and call
mars_lander_sim.ros.graph.landing_nodes; test/test_graph_launch.py checks they agree).
Start order does not matter: the dynamics node waits for the GNC and the recorder's
/recorder/ready. The launch ends when both the dynamics node and the recorder (if any) have
exited; it fails (non-zero exit of `ros2 launch`, one "[ERROR] [launch]: ..." line naming the
node and its exit code) when the dynamics node or the recorder exits non-zero (a failed
recording, a run with missed or rejected commands, aborted or diverged: docs/reliability.md)
or the GNC exited non-zero during the landing.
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
#: the nodes whose end ends the landing
ENDS = ("dynamics_node", "recorder")


def node_specs(values: dict[str, str]) -> list[Any]:
    """The NodeSpecs (name, executable, parameters) for launch-argument values (strings)."""
    from pathlib import Path

    from mars_lander_sim.core.landing_spec import LandingSpec
    from mars_lander_sim.ros.graph import dynamics_params, landing_nodes

    v = {k: values.get(k, d) for k, (d, _) in ARGS.items()}
    generated = v["terrain"] == "generated"
    spec = LandingSpec.resolve(v["case"] or None, thrusters=v["thrusters"], t_end=float(v["t_end"]) or None,
                               site=(25.0, 25.0) if generated else (0.0, 0.0),
                               terrain="service" if generated else v["terrain"])
    terrain = None
    if generated:
        c = spec.conditions
        terrain = {"seed": int(v["terrain_seed"]), "preset": v["terrain_preset"],
                   "slope_deg": c.alpha_s_deg, "slope_azimuth_deg": c.beta_s_deg}
    return landing_nodes(dynamics_params(spec, timeout_policy=v["timeout_policy"]),
                         gnc=None if v["gnc"] == "none" else v["gnc"], terrain_params=terrain,
                         bag=Path(v["record"]) if v["record"] else None,
                         custom_data=spec.to_custom_data())


class LandingEnd:
    """OnProcessExit bookkeeping: shut down once every node of ENDS present has exited; raise
    (so `ros2 launch` logs one error line and exits non-zero) on a failure."""

    def __init__(self, names: list[str]) -> None:
        self.waiting = {n for n in ENDS if n in names}
        self.failures: list[str] = []
        self.over = False

    def __call__(self, name: str, code: int | None) -> bool:
        """Record that ``name`` exited with ``code``; True when the launch should shut down."""
        if self.over:
            return False
        if code not in (0, None):
            self.failures.append(f"{name} exited with code {code}")
            if name in self.waiting:  # a failed recorder or dynamics: stop now
                self.over = True
                raise RuntimeError("; ".join(self.failures) + " (see its output above)")
        self.waiting.discard(name)
        if not self.waiting:
            self.over = True
            if self.failures:
                raise RuntimeError("; ".join(self.failures) + " (see its output above)")
            return True
        return False


def generate_launch_description():  # noqa: ANN201 - launch API
    from launch import LaunchDescription
    from launch.actions import DeclareLaunchArgument, EmitEvent, OpaqueFunction, RegisterEventHandler
    from launch.event_handlers import OnProcessExit
    from launch.events import Shutdown
    from launch.substitutions import LaunchConfiguration
    from launch_ros.actions import Node

    def setup(context, *args, **kwargs):  # noqa: ANN001, ANN202
        values = {k: LaunchConfiguration(k).perform(context) for k in ARGS}
        specs = node_specs(values)
        end = LandingEnd([s.name for s in specs])
        actions = []
        for spec in specs:
            node = Node(package="mars_lander", executable=spec.exe, name=None,
                        parameters=[spec.params], output="screen")

            def on_exit(event, ctx, _name=spec.name):  # noqa: ANN001, ANN202
                if end(_name, event.returncode):
                    return [EmitEvent(event=Shutdown(reason="landing ended"))]
                return None

            actions += [node, RegisterEventHandler(OnProcessExit(target_action=node, on_exit=on_exit))]
        return actions

    return LaunchDescription(
        [DeclareLaunchArgument(k, default_value=d, description=h) for k, (d, h) in ARGS.items()]
        + [OpaqueFunction(function=setup)])
