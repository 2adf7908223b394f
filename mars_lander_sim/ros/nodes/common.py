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
from rclpy.exceptions import ParameterException
from rclpy.executors import ExternalShutdownException

from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from mars_lander_sim.common.errors import ConfigError, LanderError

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


_KINDS = {bool: "a boolean", int: "an integer", float: "a double", str: "a string", list: "a list"}


def declare(node: Node, name: str, default: Any, description: str,
            lo: float | None = None, hi: float | None = None) -> Any:
    """Declare a read-only parameter with a descriptor (range when given) and return its value.

    The descriptor allows dynamic typing so that rclpy never raises its type exception; the
    value is then checked here: an integer given for a double (``-p t_end:=1``) is taken as
    that double, any other type mismatch or a value out of range is a one-line ConfigError.
    """
    desc = ParameterDescriptor(description=description, read_only=True, dynamic_typing=True)
    if lo is not None and hi is not None:
        if isinstance(default, bool) or not isinstance(default, (int, float)):
            raise TypeError(f"range given for non-numeric parameter {name}")
        if isinstance(default, int):
            desc.integer_range = [IntegerRange(from_value=int(lo), to_value=int(hi), step=0)]
        else:
            desc.floating_point_range = [FloatingPointRange(from_value=float(lo),
                                                            to_value=float(hi), step=0.0)]
    override = getattr(node, "_parameter_overrides", {}).get(name)
    if override is not None:  # coerce first, so that `ros2 param get` shows a double too
        value = coerce_parameter(name, override.value, default, lo, hi)
        return node.declare_parameter(name, value, desc, ignore_override=True).value
    value = node.declare_parameter(name, default, desc).value
    return coerce_parameter(name, value, default, lo, hi)


def coerce_parameter(name: str, value: Any, default: Any, lo: float | None = None,
                     hi: float | None = None) -> Any:
    """``value`` as the type of ``default`` (int -> float allowed), within [lo, hi]."""
    want = type(default)
    if want is float and isinstance(value, int) and not isinstance(value, bool):
        value = float(value)
    elif want in (list, tuple) and isinstance(value, (list, tuple)):
        value = list(value)
    if type(value) is not (list if want is tuple else want):
        raise ConfigError(f"parameter {name} must be {_KINDS.get(want, want.__name__)}, "
                          f"got {_KINDS.get(type(value), type(value).__name__)} {value!r}")
    if lo is not None and hi is not None and isinstance(value, (int, float)) and not (lo <= value <= hi):
        raise ConfigError(f"parameter {name}={value!r} is outside [{lo:g}, {hi:g}]")
    return value


#: Environment variable choosing the executor of the graph's busy nodes (dynamics, GNC, recorder):
#: ``events`` (default: rclpy.experimental.EventsExecutor, callbacks dispatched from C++) or
#: ``single`` (rclpy's SingleThreadedExecutor, the Python wait-set loop).
EXECUTOR_ENV = "MARS_LANDER_ROS_EXECUTOR"


def make_executor() -> Any:
    """The executor named by ``$MARS_LANDER_ROS_EXECUTOR`` (docs/graph.md, "Throughput").

    The events executor handles one callback in about a tenth of the Python executor's time
    (scripts/bench_graph.py); ``single`` is kept as the fallback of a rclpy without it.
    """
    import os

    choice = os.environ.get(EXECUTOR_ENV, "events").strip().lower() or "events"
    if choice not in ("events", "single"):
        raise ConfigError(f"{EXECUTOR_ENV} must be 'events' or 'single', not {choice!r}")
    if choice == "events":
        try:
            from rclpy.experimental import EventsExecutor
        except ImportError:
            choice = "single"
        else:
            return EventsExecutor()
    from rclpy.executors import SingleThreadedExecutor

    return SingleThreadedExecutor()


def spin_loop(node: Node) -> None:
    """Spin ``node`` on ``make_executor()`` until shutdown, returning to Python every 0.1 s
    (so that SIGINT and SIGTERM are handled: the events executor's own ``spin`` blocks them)."""
    executor = make_executor()
    executor.add_node(node)
    try:
        while rclpy.ok():
            executor.spin_once(timeout_sec=0.1)
    finally:
        executor.remove_node(node)


class Inbox:
    """Raw subscriptions read through one rcl wait set, without an executor (the lockstep's
    hot path: docs/graph.md "Throughput").

    ``poll(timeout_s)`` waits (GIL released) until a message is on any of the subscriptions, a
    SIGINT arrives or the timeout passes, then takes every message waiting on each ready
    subscription (a burst in one wake-up) and hands its CDR bytes to that subscription's
    handler; it returns the number of messages taken. The subscriptions must not also be spun
    by an executor meanwhile (``Executor.remove_node`` first): both would take the messages.
    ``ExternalShutdownException`` once the context is shut down (SIGINT, SIGTERM).
    """

    def __init__(self, node: Node, handlers: list[tuple[Any, Callable[[bytes], None]]]) -> None:
        from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
        from rclpy.signals import SignalHandlerGuardCondition

        if not all(sub.raw for sub, _ in handlers):
            raise TypeError("Inbox takes raw=True subscriptions only")
        self.context = node.context
        self.handlers = list(handlers)
        self._sigint = SignalHandlerGuardCondition(context=node.context)
        self._ws = _rclpy.WaitSet(len(handlers), 1, 0, 0, 0, 0, node.context.handle)

    def poll(self, timeout_s: float) -> int:
        """Wait up to ``timeout_s`` s (0: do not wait) and take everything that has arrived."""
        ws = self._ws
        ws.clear_entities()
        index = [ws.add_subscription(sub.handle) for sub, _ in self.handlers]
        ws.add_guard_condition(self._sigint.handle)
        ws.wait(max(0, int(timeout_s * 1e9)))
        taken = 0
        for i, (sub, handle) in zip(index, self.handlers):
            if ws.is_ready("subscription", i):
                while (got := sub.handle.take_message(sub.msg_type, True)) is not None:
                    handle(got[0])
                    taken += 1
        if not self.context.ok():
            raise ExternalShutdownException()
        return taken

    def destroy(self) -> None:
        """Unregister the SIGINT guard condition and release the wait set, before the node's
        subscriptions are destroyed (the wait set holds their handles between polls; rclpy's
        own executors build theirs per wait, inside the entities' use)."""
        self._ws.clear_entities()
        self._ws.destroy_when_not_in_use()
        self._sigint.destroy()


def spin_node(factory: Callable[[], Node], name: str, args: list[str] | None = None,
              errors: tuple[type[BaseException], ...] = (Exception,),
              run: Callable[[Any], Any] = rclpy.spin,
              interrupt_code: int | Callable[[Any], int] = 0,
              cleanup: Callable[[Any], None] | None = None) -> int:
    """The Jazzy node main (docs: STYLE #5), shared by every node of the project.

    rclpy.init, build the node with `factory`, `run` it (default rclpy.spin; a node with its
    own loop passes that; ``node.exit_code``, if the node sets it, is the exit code); Ctrl-C and an external shutdown
    end it with `interrupt_code` (or `interrupt_code(node)`); an error of `errors`, a
    LanderError or an rclpy parameter error while building or running prints one line
    `name: error: ...` and exits 2;
    in every case `cleanup(node)` (e.g. close a bag), then the node is destroyed and rclpy shut
    down.
    """
    from mars_lander_sim.ros.nodes import restore_handlers, watch_parent

    restore_handlers()  # the quiet start-up handlers end here (nodes/__init__.py)
    rclpy.init(args=args)
    watch_parent(name)  # a graph's child ends with its parent (nodes/__init__.py)
    node = None
    code = 0
    try:
        node = factory()
        run(node)
        code = int(getattr(node, "exit_code", 0) or 0)  # a node may set its own (dynamics_node)
    except (KeyboardInterrupt, ExternalShutdownException):
        code = interrupt_code(node) if callable(interrupt_code) else interrupt_code
    except (*errors, LanderError, ParameterException) as err:  # type: ignore[misc]  # rclpy's is untyped
        print(f"{name}: error: {' '.join(str(err).split()) or type(err).__name__}", file=sys.stderr)
        code = 2
    finally:
        if node is not None:
            if cleanup is not None:
                cleanup(node)
            node.destroy_node()
        rclpy.try_shutdown()
    from mars_lander_sim.ros.nodes import fast_exit, running_as_executable

    if running_as_executable():
        fast_exit(code)  # skip the 1.4 s interpreter teardown (nodes/__init__.py)
    return code
