"""Exit codes of a graph run (dynamics_node and `mars-lander graph`; docs/reliability.md).

A module of its own, without imports, so that `mars-lander graph` (ros/graph.py) knows them
without loading the core (the stepper and scipy) before it starts the node processes;
``lockstep`` re-exports them.
"""
from __future__ import annotations

EXIT_OK = 0            # every command answered and applied, the run ended normally
EXIT_USAGE = 2         # bad parameters or options (one line)
EXIT_MISSED = 3        # commands missing (silent or slow GNC): the timeout policy was applied
EXIT_REJECTED = 4      # commands rejected (NaN, inf, negative or over-limit thrust)
EXIT_GNC_EXITED = 5    # the GNC process ended before the landing did (graph only)
EXIT_ABORTED = 6       # timeout_policy abort stopped the run
EXIT_DIVERGED = 7      # the state diverged (PhysicsError): the run was stopped
EXIT_NODE_FAILED = 8   # a node of the graph failed (dynamics or recorder crashed, wall timeout)
EXIT_MEANING = {EXIT_OK: "ok", EXIT_USAGE: "bad input", EXIT_MISSED: "missed commands",
                EXIT_REJECTED: "rejected commands", EXIT_GNC_EXITED: "GNC exited during the run",
                EXIT_ABORTED: "aborted", EXIT_DIVERGED: "diverged", EXIT_NODE_FAILED: "node failed"}
