"""ROS 2 nodes of the simulation (the only place in mars_lander_sim that imports rclpy).

Importing this package (the first thing every node's console script does) makes a SIGINT or
SIGTERM that arrives while the node is still importing its modules end the process quietly
with exit code 0 and one line ("stopped during start-up"), instead of a KeyboardInterrupt
traceback out of some import: `ros2 launch` stops every node when one fails, often before
the others have finished importing. ``common.spin_node`` puts the normal handlers back
before ``rclpy.init``.
"""
from __future__ import annotations

import os
import signal
import sys


def _stopped_during_start_up(signum: int, frame: object) -> None:
    name = os.path.basename(sys.argv[0]) if sys.argv and sys.argv[0] else "node"
    print(f"{name}: stopped during start-up ({signal.Signals(signum).name})", file=sys.stderr)
    sys.stderr.flush()
    os._exit(0)


def install_start_up_handlers() -> None:
    """Quiet SIGINT/SIGTERM until ``restore_handlers`` (main thread only)."""
    try:
        signal.signal(signal.SIGINT, _stopped_during_start_up)
        signal.signal(signal.SIGTERM, _stopped_during_start_up)
    except ValueError:  # not the main thread (e.g. imported by a test runner's worker)
        pass


def restore_handlers() -> None:
    """Python's default SIGINT (KeyboardInterrupt) and SIGTERM handlers."""
    try:
        signal.signal(signal.SIGINT, signal.default_int_handler)
        signal.signal(signal.SIGTERM, signal.SIG_DFL)
    except ValueError:
        pass


#: Set to "1" by the graph (ros/graph.py) in its children's environment: such a node ends itself
#: when the process that started it is gone (a SIGKILLed campaign worker, a test runner that timed
#: out), instead of living on as an orphan that holds its domain and a core
#: (``watch_parent``).
WATCH_PARENT_ENV = "MARS_LANDER_WATCH_PARENT"


def watch_parent(name: str, period_s: float = 0.5, grace_s: float = 5.0) -> bool:
    """If WATCH_PARENT_ENV is "1": a daemon thread that checks every ``period_s`` s whether this
    process's parent has changed (it died and the process was re-parented); then it prints one
    line ``name: error: ...``, sends this process SIGINT (the graph's own stop signal: the node's
    normal clean-up runs) and, if the process still runs ``grace_s`` s later, exits with code 3.
    Returns whether the watch runs."""
    if os.environ.get(WATCH_PARENT_ENV, "") != "1":
        return False
    import threading
    import time

    ppid = os.getppid()

    def watch() -> None:
        while os.getppid() == ppid:
            time.sleep(period_s)
        print(f"{name}: error: the process that started it (pid {ppid}) is gone; stopping",
              file=sys.stderr, flush=True)
        os.kill(os.getpid(), signal.SIGINT)
        time.sleep(grace_s)
        os._exit(3)

    threading.Thread(target=watch, name="watch-parent", daemon=True).start()
    return True


#: The node executables (console scripts) of the graph.
EXECUTABLES = frozenset({"dynamics_node", "gnc_node", "flight_gnc_node", "terrain_node", "recorder", "player"})


def running_as_executable() -> bool:
    """True in a node's own process (started as one of EXECUTABLES), not when imported."""
    return os.path.basename(sys.argv[0] if sys.argv else "") in EXECUTABLES


def fast_exit(code: int) -> None:
    """End the process now with ``code``: Python's and C's buffers flushed, no interpreter
    teardown. Measured: the teardown of a node process (numba, LLVM, rclpy, scipy modules)
    takes 1.4 s after its work is done, on the graph's critical path (the dynamics' exit ends
    the landing). Called by ``common.spin_node`` only after the node's clean-up (bag closed,
    status written, node destroyed, rclpy shut down), and only in a node's own process."""
    import ctypes

    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except (OSError, ValueError, AttributeError):
            pass
    try:
        ctypes.CDLL(None).fflush(None)  # C stdio (rcutils' log lines)
    except (OSError, AttributeError):
        pass
    os._exit(code)


if running_as_executable():
    install_start_up_handlers()
