"""Offline evaluation of a recorded run: its trajectory, its config and its six observations.

Built on bag I/O (bagio) and message conversion (graphmsgs); bagio itself knows nothing of
the lander's messages beyond their types.
"""
from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from mars_lander_sim.common.errors import BagError
from mars_lander_sim.core.config import load_lander_config
from mars_lander_sim.core.criteria import observations
from mars_lander_sim.ros.bagio import OBS_TOPIC, STATE_TOPIC, TOPIC_TYPES, BagReader, load_states
from mars_lander_sim.ros.graphmsgs import (observations_dict, surface_from_description, trajectory_from_cdr,
                                           trajectory_from_states)


def load_trajectory(path: str | Path, cfg: Any = None, topic: str = STATE_TOPIC) -> Any:
    """The ``Trajectory`` (N = 1) recorded on ``topic`` (LanderState at every output instant).

    ``cfg``: the run's LanderConfig (default: the one named in the bag's custom_data).
    """
    states = load_states(path, topic)
    if cfg is None:
        with BagReader(path) as reader:
            cfg = config_from_custom(reader.custom_data)
    return trajectory_from_states(states, cfg)


RUN_KEYS = ("mars_lander.config", "mars_lander.overrides", "mars_lander.case",
            "mars_lander.thrusters_on")


def config_from_custom(custom: dict[str, str]) -> Any:
    """The LanderConfig a run used, from its bag's custom_data: the recorded LandingSpec
    (``mars_lander.spec``), else the older config path + JSON overrides keys."""
    from mars_lander_sim.core.landing_spec import LandingSpec

    spec = LandingSpec.from_custom_data(custom)
    if spec is not None:
        return spec.cfg
    path = custom.get("mars_lander.config") or None
    try:
        overrides = json.loads(custom.get("mars_lander.overrides") or "{}")
    except json.JSONDecodeError as err:
        raise BagError(f"bad mars_lander.overrides in the bag's custom_data: {err}") from err
    cfg = load_lander_config(path)
    return cfg.with_updates(**overrides) if overrides else cfg


def evaluate_bag(path: str | Path, cfg: Any = None) -> Any:
    """The six observations and the verdict (``criteria.Observations``, N = 1) from a bag.

    Needs /lander/state (every output instant) and /terrain/description; ``cfg`` defaults to
    the config recorded in the bag's custom_data (else the default lander.yaml).
    """
    desc_topic = "/terrain/description"
    with BagReader(path) as reader:
        reader.require(STATE_TOPIC, TOPIC_TYPES[STATE_TOPIC])
        reader.require(desc_topic, TOPIC_TYPES[desc_topic])
        if cfg is None:
            cfg = config_from_custom(reader.custom_data)
        states = [(t, data) for _, _, t, data in reader.raw_messages([STATE_TOPIC])]
        desc = terrain_used([m for _, _, m in reader.messages([desc_topic])], path)
        traj = trajectory_from_cdr(states, cfg, reader.decoder(TOPIC_TYPES[STATE_TOPIC]))
    return observations(traj, surface_from_description(desc), cfg)


def terrain_used(descriptions: list[Any], path: Any = "") -> Any:
    """The TerrainDescription of the terrain the dynamics used: the one whose source the
    dynamics node labelled ``dynamics_node:...`` (the last such), else the only one."""
    own = [d for d in descriptions if str(d.source).startswith("dynamics_node")]
    if own:
        return own[-1]
    if len(descriptions) == 1:
        return descriptions[0]
    sources = sorted({str(d.source) for d in descriptions})
    raise BagError(f"bag {path}: {len(descriptions)} terrain descriptions ({', '.join(sources)}) and "
                   "none from dynamics_node: which terrain the run used is unknown")


def load_recorded_observations(path: str | Path, topic: str = OBS_TOPIC) -> dict[str, Any]:
    """The last StabilityObservations on ``topic`` as a dict (what the run itself reported)."""
    with BagReader(path) as reader:
        reader.require(topic, TOPIC_TYPES[OBS_TOPIC])
        last = None
        for _, _, msg in reader.messages([topic]):
            last = msg
    return observations_dict(last)
