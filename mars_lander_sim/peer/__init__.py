"""Peer simulators of the same lander, for benchmarks and an independent diagnosis corpus.

`mars_lander_sim.peer.mujoco_lander` builds the lander of `config/lander.yaml` in MuJoCo
(docs/peer_mujoco.md). MuJoCo is an optional benchmark dependency (requirements-bench.txt),
imported lazily: nothing here is needed to run the project's own simulator.

Layering: this package imports only mars_lander_sim.common and mars_lander_sim.core.
"""
from __future__ import annotations

from mars_lander_sim.common.errors import PeerError

__all__ = ["PeerError"]
