"""The campaign's arms: which controller each one runs, its fingerprint, and building it.

An arm is one controller run over every sample of the campaign (common random numbers: the
same sites, conditions and terrain for every arm). Controllers, by name (`ArmConfig.controller`):

- `paper`: the paper's law, Eq. 3-4 (`mars_lander_gnc.law.PaperAttitudeLaw`, config/gnc.yaml);
- `flight`: the flight-like GNC (`mars_lander_gnc.flight.FlightGnc`, config/flight_gnc.yaml);
- `none`: thrusters off (Section 6.3's twin);
- `pkg.mod:Class`, or the name of an entry point of the group `mars_lander.controllers`
  whose value is `pkg.mod:Class`: a user's class implementing the stepper's Controller
  interface (`mars_lander_sim.core.stepper.Controller`): `Class(**params)` is built once per
  batch and called `ctrl(t, attitude (N,3) rad, rates (N,3) rad/s, active (N,) bool) -> (N,10) N`
  at every control instant, batched like the paper's law (rows must not couple);
- `ros:EXECUTABLE`: a GNC that is a ROS 2 node (anything that passes `gnc-check`), run one
  landing at a time through the lockstep graph (`mars_lander_sim.ros.graph_campaign`).

The fingerprint of an arm (its name, kind, resolved parameters, and for a user class the sha256
of its module's source, for a node the sha256 of the executable and of the ROS layer) is stored
per arm in the run's manifest: an arm resumed with another controller is refused by name.
"""

from __future__ import annotations

import hashlib
import importlib
import inspect
import json
import re
from dataclasses import dataclass, field
from importlib import metadata
from pathlib import Path
from typing import Any

from mars_lander_sim.campaign.config import ArmConfig, CampaignConfig
from mars_lander_sim.common.errors import CampaignError

ENTRY_POINT_GROUP = "mars_lander.controllers"
BUILTIN = ("paper", "flight", "none")


@dataclass(frozen=True)
class Arm:
    """A resolved arm (picklable): name, kind (paper, flight, none, python, ros), target
    ('pkg.mod:Class' or the executable's path), controller config file, params, fingerprint."""

    name: str
    kind: str
    target: str = ""
    config: str | None = None
    params: dict[str, Any] = field(default_factory=dict, hash=False)
    fingerprint: dict[str, Any] = field(default_factory=dict, hash=False)

    @property
    def thrusters_on(self) -> bool:
        """False only for the `none` arm."""
        return self.kind != "none"

    @property
    def spec(self) -> str:
        """The controller as the user wrote it (for messages and re-run commands)."""
        return {"python": self.target, "ros": f"ros:{self.target}"}.get(self.kind, self.kind)


def _safe(name: str) -> str:
    return re.sub(r"[^A-Za-z0-9_.+]", "_", name).lstrip(".") or "arm"


def _entry_point(name: str) -> str | None:
    for ep in metadata.entry_points(group=ENTRY_POINT_GROUP):
        if ep.name == name:
            return str(ep.value)
    return None


def load_class(target: str) -> type:
    """Import `pkg.mod:Class` (CampaignError with one line if it cannot be)."""
    mod_name, sep, cls_name = target.partition(":")
    if not sep or not mod_name or not cls_name:
        raise CampaignError(f"controller {target!r}: expected paper, flight, none, "
                            f"pkg.mod:Class, ros:EXECUTABLE or a {ENTRY_POINT_GROUP} entry point")
    try:
        module = importlib.import_module(mod_name)
    except Exception as err:  # noqa: BLE001 - a user's module may raise anything on import
        raise CampaignError(f"controller {target!r}: cannot import {mod_name}: "
                            f"{type(err).__name__}: {err}") from err
    obj: Any = module
    for part in cls_name.split("."):
        obj = getattr(obj, part, None)
        if obj is None:
            raise CampaignError(f"controller {target!r}: {mod_name} has no {cls_name}")
    if not callable(obj):
        raise CampaignError(f"controller {target!r} is not callable")
    return obj


def _source_sha256(obj: Any) -> str:
    try:
        path = inspect.getsourcefile(obj) or inspect.getfile(obj)
        return hashlib.sha256(Path(path).read_bytes()).hexdigest()
    except (TypeError, OSError):
        return "unknown"


def _gnc_config(kind: str, cfg_path: str | None, params: dict[str, Any]) -> Any:
    """PaperGains or FlightGncConfig from the arm's YAML file (default config/...) and params."""
    from mars_lander_gnc._config import build_model
    from mars_lander_gnc.flight import FlightGncConfig, load_flight_config
    from mars_lander_gnc.law import PaperGains, load_gnc_config

    base = load_gnc_config(cfg_path) if kind == "paper" else load_flight_config(cfg_path)
    if not params:
        return base
    model = PaperGains if kind == "paper" else FlightGncConfig
    return build_model(model, {**base.model_dump(), **params}, f"arm params ({kind})")


def _ros_fingerprint(exe: Path) -> dict[str, str]:
    import mars_lander_sim.ros as ros_pkg

    h = hashlib.sha256()
    base = Path(next(iter(ros_pkg.__path__)))
    for f in sorted(base.rglob("*.py")):
        h.update(f.relative_to(base).as_posix().encode() + b"\0" + f.read_bytes())
    return {"executable_sha256": hashlib.sha256(exe.read_bytes()).hexdigest(),
            "ros_layer_sha256": h.hexdigest()[:16]}


def resolve_arm(a: ArmConfig, graph: dict[str, Any] | None = None) -> Arm:
    """Check an arm's controller (import the class, find the executable, load the config) and
    fingerprint it. GncError / CampaignError with one line if it is not usable."""
    ctrl = a.controller.strip()
    ep = None
    if ctrl in BUILTIN:
        kind, target = ctrl, ""
    elif ctrl.startswith("ros:"):
        kind, target = "ros", ctrl[4:]
    else:
        ep = _entry_point(ctrl)
        kind, target = "python", ep or ctrl
    fp: dict[str, Any] = {"kind": kind, "controller": ctrl}
    if kind in ("paper", "flight"):
        fp["config"] = _gnc_config(kind, a.config, a.params).model_dump(mode="json")
    elif kind == "none":
        if a.config or a.params:
            raise CampaignError("the 'none' arm takes no config or params")
    elif kind == "python":
        if a.config:
            raise CampaignError(f"arm {ctrl!r}: a Python controller takes params, not a config file")
        cls = load_class(target)
        fp.update(target=target, params=a.params, source_sha256=_source_sha256(cls))
    else:
        from mars_lander_sim.ros.graph import executable

        exe = executable(target)
        target = str(exe)
        fp.update(target=target, params=a.params, graph=graph or {}, **_ros_fingerprint(exe))
    default = {"python": ctrl if kind == "python" and ep else target.rpartition(":")[2],
               "ros": Path(target).stem}.get(kind, kind)
    name = a.name or _safe(default)
    fp["hash"] = hashlib.sha256(json.dumps(fp, sort_keys=True, default=str).encode()).hexdigest()[:16]
    fp["spec"] = {**a.model_dump(mode="json"), "name": name}  # to rebuild the arm (not hashed)
    return Arm(name=name, kind=kind, target=target, config=a.config, params=dict(a.params),
               fingerprint=fp)


def resolve_arms(cfg: CampaignConfig) -> list[Arm]:
    """The campaign's arms, resolved; CampaignError if two have the same name."""
    graph = {"gnc_timeout_s": cfg.gnc_timeout_s, "timeout_policy": cfg.gnc_timeout_policy}
    arms = [resolve_arm(a, graph) for a in cfg.arm_list()]
    seen: set[str] = set()
    for arm in arms:
        if arm.name in seen:
            raise CampaignError(f"two arms are named {arm.name!r}; name them: --arms "
                                f"{arm.name}=...,other={arm.spec}")
        seen.add(arm.name)
    return arms


def make_controller(arm: Arm) -> Any:
    """A fresh controller for one batch of an in-process arm (None for `none`)."""
    if arm.kind == "none":
        return None
    if arm.kind == "paper":
        from mars_lander_gnc.law import PaperAttitudeLaw

        return PaperAttitudeLaw(_gnc_config("paper", arm.config, arm.params))
    if arm.kind == "flight":
        from mars_lander_gnc.flight import FlightGnc

        return FlightGnc(_gnc_config("flight", arm.config, arm.params))
    if arm.kind == "python":
        cls = load_class(arm.target)
        try:
            return cls(**arm.params)
        except Exception as err:  # noqa: BLE001 - a user's constructor
            raise CampaignError(f"controller {arm.target}(**{arm.params}) failed: "
                                f"{type(err).__name__}: {err}") from err
    raise CampaignError(f"arm {arm.name} ({arm.kind}) has no in-process controller")
