"""Helpers shared by the nodes of mars_lander_sim: QoS profiles, type lookup, parameters.

QoS of the graph (docs/icd.md): every topic is RELIABLE. The dynamics node publishes with
TRANSIENT_LOCAL durability (a late subscriber of any durability still matches and gets the
last samples); subscribers use VOLATILE, which matches publishers of either durability.
"""
from __future__ import annotations

import importlib
from typing import Any

from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

#: Publisher QoS of the dynamics node (depth: samples kept for late joiners).
PUB_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=100,
                     reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.TRANSIENT_LOCAL)
#: Subscriber QoS of the graph (VOLATILE matches both durabilities).
SUB_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1000,
                     reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.VOLATILE)


def msg_class(msgtype: str) -> Any:
    """The rclpy message class of ``pkg/msg/Name``."""
    pkg, kind, name = msgtype.split("/")
    return getattr(importlib.import_module(f"{pkg}.{kind}"), name)


def declare(node: Node, name: str, default: Any, description: str,
            lo: float | None = None, hi: float | None = None) -> Any:
    """Declare a parameter with a descriptor (range when given) and return its value."""
    desc = ParameterDescriptor(description=description, read_only=True)
    if lo is not None and hi is not None:
        if isinstance(default, bool) or not isinstance(default, (int, float)):
            raise TypeError(f"range given for non-numeric parameter {name}")
        if isinstance(default, int):
            desc.integer_range = [IntegerRange(from_value=int(lo), to_value=int(hi), step=0)]
        else:
            desc.floating_point_range = [FloatingPointRange(from_value=float(lo),
                                                            to_value=float(hi), step=0.0)]
    return node.declare_parameter(name, default, desc).value
