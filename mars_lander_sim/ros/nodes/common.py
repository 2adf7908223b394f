"""Helpers shared by the nodes of mars_lander_sim: QoS profiles, type lookup, parameters.

QoS of the graph (docs/icd.md): every topic RELIABLE, KEEP_ALL, VOLATILE, except the latched
/terrain/description (TRANSIENT_LOCAL, depth 1). VOLATILE subscribers match publishers of
either durability.
"""
from __future__ import annotations

import importlib
import sys
from collections.abc import Callable
from typing import Any

import rclpy
from rclpy.executors import ExternalShutdownException

from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

#: Publisher QoS of the dynamics node: KEEP_ALL so that no sample is dropped while a slow
#: reader (the recorder) acknowledges; VOLATILE, as the node waits for its peers to match.
PUB_QOS = QoSProfile(history=HistoryPolicy.KEEP_ALL, reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.VOLATILE)
#: Subscriber QoS of the graph (VOLATILE matches both durabilities; KEEP_ALL loses nothing).
SUB_QOS = QoSProfile(history=HistoryPolicy.KEEP_ALL, reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.VOLATILE)
#: Topics published once and latched (TRANSIENT_LOCAL, depth 1), e.g. by terrain_node.
LATCHED_TOPICS = frozenset({"/terrain/description"})
LATCHED_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1,
                         reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.TRANSIENT_LOCAL)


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


def spin_node(factory: Callable[[], Node], name: str, args: list[str] | None = None,
              errors: tuple[type[BaseException], ...] = (Exception,),
              run: Callable[[Any], None] = rclpy.spin, interrupt_code: int = 0,
              cleanup: Callable[[Any], None] | None = None) -> int:
    """The Jazzy node main (docs: STYLE #5), shared by every node of the project.

    rclpy.init, build the node with `factory`, `run` it (default rclpy.spin; a node with its
    own loop passes that); Ctrl-C and an external shutdown end it with `interrupt_code`; an
    error of `errors` while building or running prints one line `name: error: ...` and exits 2;
    in every case `cleanup(node)` (e.g. close a bag), then the node is destroyed and rclpy shut
    down.
    """
    rclpy.init(args=args)
    node = None
    code = 0
    try:
        node = factory()
        run(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        code = interrupt_code
    except errors as err:
        print(f"{name}: error: {' '.join(str(err).split())}", file=sys.stderr)
        code = 2
    finally:
        if node is not None:
            if cleanup is not None:
                cleanup(node)
            node.destroy_node()
        rclpy.try_shutdown()
    return code
