"""The ROS side shared by both GNC nodes: parameters from a config model, Imu in, command out.

Per docs/icd.md (GNC side): one ThrusterCommand per Imu, published from the Imu callback, with
header.stamp copied from the Imu and sequence = 0, 1, 2, ... The thruster window follows
/lander/phase. Node parameters mirror the fields of the config model (defaults from
config/*.yaml); only the fields in `runtime_fields` may change at run time.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import annotated_types as at
from mars_lander_msgs.msg import PhaseEvent, ThrusterCommand
from pydantic import BaseModel
from rcl_interfaces.msg import FloatingPointRange, ParameterDescriptor, SetParametersResult
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.serialization import deserialize_message
from sensor_msgs.msg import Imu

from mars_lander_gnc.errors import GncError
from mars_lander_gnc.runtime import ThrusterWindow, stamp_ns
from mars_lander_sim.ros.cdrpack import decode_imu, encode_thrust_command

#: RELIABLE, KEEP_LAST, VOLATILE: matches publishers of either durability (docs/icd.md).
GNC_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=100, reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.VOLATILE)


def _descriptor(field: Any, runtime: bool) -> ParameterDescriptor:
    lo, hi = -1.0e300, 1.0e300
    for m in field.metadata:
        if isinstance(m, (at.Ge, at.Gt)):
            lo = float(m.ge if isinstance(m, at.Ge) else m.gt)  # type: ignore[arg-type]
        elif isinstance(m, (at.Le, at.Lt)):
            hi = float(m.le if isinstance(m, at.Le) else m.lt)  # type: ignore[arg-type]
    desc = ParameterDescriptor(description=field.description or "", dynamic_typing=True,
                               additional_constraints="" if runtime else "fixed after start")
    if lo > -1.0e300 and hi < 1.0e300:
        desc.floating_point_range = [FloatingPointRange(from_value=lo, to_value=hi, step=0.0)]
    return desc


class GncNodeBase(Node):
    """A GNC node: builds `core = make_core(cfg)` from parameters, answers each Imu at once."""

    def __init__(self, name: str, defaults: BaseModel, make_core: Callable[[Any], Any],
                 build_cfg: Callable[[dict[str, Any], str], BaseModel], runtime_fields: frozenset[str],
                 *, imu_topic: str = "/lander/imu", phase_topic: str = "/lander/phase",
                 cmd_topic: str = "/gnc/thrust_cmd", qos: QoSProfile = GNC_QOS) -> None:
        super().__init__(name)
        if not self.get_parameter("use_sim_time").value:
            self.set_parameters([Parameter("use_sim_time", Parameter.Type.BOOL, True)])
            if "use_sim_time" in getattr(self, "_parameter_overrides", {}):  # given explicitly
                self.get_logger().warning("use_sim_time:=false overridden to true: the GNC runs on "
                                          "the dynamics' /clock only (docs/icd.md section 4)")
            else:
                self.get_logger().info("use_sim_time set to true (the GNC runs on the dynamics' /clock)")
        self._build_cfg, self._make_core, self._runtime = build_cfg, make_core, runtime_fields
        values: dict[str, Any] = {}
        for fname, field in type(defaults).model_fields.items():
            default = getattr(defaults, fname)
            default = [float(v) for v in default] if isinstance(default, tuple) else default
            values[fname] = self.declare_parameter(fname, default, _descriptor(field, fname in runtime_fields)).value
        cfg: Any = build_cfg(values, f"{name} parameters")  # GncConfigError if out of range
        self.cfg = cfg
        self.core = make_core(cfg)
        self.window = ThrusterWindow(float(cfg.window_s))
        self.sequence = 0
        self._last_t_ns: int | None = None
        self.add_on_set_parameters_callback(self._on_set_parameters)
        self._phase_sub = self.create_subscription(PhaseEvent, phase_topic, self._on_phase, qos)  # first
        # raw: the Imu's CDR bytes read field by field (cdrpack), no rclpy message object on the
        # lockstep's path (docs/graph.md "Throughput"); a subclass overriding _on_imu gets messages
        raw = type(self)._on_imu is GncNodeBase._on_imu
        self._imu_sub = self.create_subscription(Imu, imu_topic, self._on_imu_cdr if raw else self._on_imu,
                                                 qos, raw=raw)
        self._pub = self.create_publisher(ThrusterCommand, cmd_topic, qos)
        self.get_logger().info(f"{name} ready: {imu_topic} + {phase_topic} -> {cmd_topic}, window {cfg.window_s} s")

    def _on_set_parameters(self, params: list[Parameter]) -> SetParametersResult:
        changes: dict[str, Any] = {}
        for p in params:
            if p.name == "use_sim_time":
                if not p.value:
                    return SetParametersResult(successful=False, reason="the GNC runs on the dynamics' sim time only")
                continue
            if p.name not in self._runtime:
                why = "restart the node to change it" if self._runtime else "this GNC is configured at start only"
                return SetParametersResult(successful=False, reason=f"{p.name} cannot change at run time: {why}")
            changes[p.name] = p.value
        if not changes:
            return SetParametersResult(successful=True)
        values = {**self.cfg.model_dump(), **changes}
        try:
            cfg = self._build_cfg(values, "new parameters")
        except GncError as err:
            return SetParametersResult(successful=False, reason=str(err))
        self.cfg, self.core = cfg, self._make_core(cfg)
        self.get_logger().info(f"parameters changed: {changes}")
        return SetParametersResult(successful=True)

    def _on_phase(self, msg: PhaseEvent) -> None:
        self.window.on_event(int(msg.event), stamp_ns(msg.header.stamp.sec, msg.header.stamp.nanosec))

    def _on_imu(self, msg: Imu) -> None:
        """Answer one Imu message (rclpy object)."""
        o, w = msg.orientation, msg.angular_velocity
        self._answer(stamp_ns(msg.header.stamp.sec, msg.header.stamp.nanosec), (o.x, o.y, o.z, o.w), (w.x, w.y, w.z))

    def _on_imu_cdr(self, data: bytes) -> None:
        """Answer one Imu given as CDR bytes (the raw subscription)."""
        got = decode_imu(data)
        if got is None:  # not plain CDR (another encapsulation): rclpy's own deserialisation
            self._on_imu(deserialize_message(data, Imu))
        else:
            self._answer(*got)

    def _answer(self, t_ns: int, quat: tuple[float, ...], rates: tuple[float, ...]) -> None:
        """Publish the ThrusterCommand for the Imu stamped ``t_ns`` (orientation x, y, z, w; body
        rates rad/s) as CDR bytes (cdrpack.encode_thrust_command: rclpy's bytes for that message)."""
        if self._last_t_ns is not None and t_ns < self._last_t_ns:  # a new run (docs/icd.md)
            self.window = ThrusterWindow(float(self.cfg.window_s))
            self.get_logger().info(f"Imu stamp went back to {t_ns} ns: new run, window reset")
        self._last_t_ns = t_ns
        try:
            thrust = self.core.compute(t_ns * 1e-9, list(quat), list(rates), self.window.active(t_ns))
        except GncError as err:  # malformed input: answer with zero thrust, never stay silent
            self.get_logger().error(f"Imu at {t_ns} ns rejected, zero thrust sent: {err}")
            thrust = [0.0] * 10
        sec, nanosec = divmod(t_ns, 10**9)  # the Imu's header.stamp (docs/icd.md 5)
        self._pub.publish(encode_thrust_command(sec, nanosec, self.sequence, thrust))
        self.sequence += 1
