"""The improved model's extension file, ``model_extensions.yaml``: write, read, build.

Format (``format_version: 1``)::

    format_version: 1
    extensions:
      - plugin: mars_lander_sim.diagnose.candidates:StrutFriction   # pkg.module:Class
        name: strut_friction
        params: {F_c: 812.0, c_v: 2150.0}       # the term's parameters, in its Param units
        param_std: {F_c: 40.0, c_v: 310.0}      # optional, informative

Any term class of the plug-in API (diagnose/plugins.py) can be listed, built-in or the user's.
``mars-lander land --extensions FILE`` and ``mars-lander campaign --extensions FILE`` (or the
campaign config's ``extensions:``) run the model with these terms added; the Python API is
:func:`build_extensions` and ``simulate(..., extensions=...)``.

What a term assumes off its home ground: ``SimContext.normal`` is the datum plane's normal
(default level ground, (0, 0, 1)); on rough terrain the pad-force terms push along it, not along
the local surface normal. The stepper applies extension forces once per output interval and
holds them over it (docs/contracts.md), 1 ms with the default ``sim.output_dt``: an explicit
force. A stiff term is then unstable: a viscous strut friction c_v is stable while
c_v * output_dt / m_pad stays below about 2 (m_pad = 4 kg here; measured on two campaign samples
with F_c = 2500 N: c_v = 3000 N s/m halves the 24 mm stroke to 12 mm, c_v = 2e4 N s/m blows it
up to 0.93 m; set-up of test_model_extensions.py: ``run_campaign(load_campaign_config(None,
samples=2, workers=1, batch_size=2, t_end_s=0.6, paired=False, extensions=FILE), OUT)``, D_Smax
of sample 0); lower ``sim.output_dt`` for such a term.
"""
from __future__ import annotations

import hashlib
import inspect
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from mars_lander_sim.core.extensions.plugins import SimContext, load_term
from mars_lander_sim.common.errors import DiagnoseError

FORMAT_VERSION = 1


def extension_entry(cls: type, params: dict[str, float], param_std: dict[str, float] | None = None) -> dict[str, Any]:
    """One list item of the file for a term class and its fitted parameters."""
    item: dict[str, Any] = {"plugin": f"{cls.__module__}:{cls.__qualname__}", "name": getattr(cls, "name", cls.__name__),
                            "params": {k: float(v) for k, v in params.items()}}
    if param_std is not None:
        item["param_std"] = {k: float(v) for k, v in param_std.items()}
    return item


def write_extensions(path: str | Path, entries: list[dict[str, Any]]) -> Path:
    """Write the file; returns its path."""
    p = Path(path)
    p.write_text(yaml.safe_dump({"format_version": FORMAT_VERSION, "extensions": entries}, sort_keys=False))
    return p


def read_extensions(path: str | Path) -> list[tuple[type, dict[str, float]]]:
    """(term class, params) of every listed extension; DiagnoseError naming the problem."""
    p = Path(path)
    try:
        data = yaml.safe_load(p.read_text())
    except (OSError, yaml.YAMLError) as err:
        raise DiagnoseError(f"cannot read model extensions {p}: {err}") from err
    if not isinstance(data, dict) or not isinstance(data.get("extensions", []), list):
        raise DiagnoseError(f"{p}: not a model_extensions file (expected a mapping with a list 'extensions')")
    if data.get("format_version", FORMAT_VERSION) != FORMAT_VERSION:
        raise DiagnoseError(f"{p}: format_version {data.get('format_version')!r}, this tool reads {FORMAT_VERSION}")
    out = []
    for i, item in enumerate(data.get("extensions") or []):
        if not isinstance(item, dict) or "plugin" not in item:
            raise DiagnoseError(f"{p}: extension {i} has no 'plugin: pkg.module:Class'")
        try:
            cls = load_term(str(item["plugin"]))
        except DiagnoseError as err:
            raise DiagnoseError(f"{p}: extension {i}: {err}") from err
        params = item.get("params") or {}
        missing = [prm.name for prm in cls.params if prm.name not in params]
        unknown = sorted(set(params) - {prm.name for prm in cls.params})
        if missing or unknown:
            raise DiagnoseError(f"{p}: extension {i} ({cls.name}): missing parameters {missing}, unknown {unknown}")
        try:
            vals = {k: float(v) for k, v in params.items()}
        except (TypeError, ValueError) as err:
            raise DiagnoseError(f"{p}: extension {i} ({cls.name}): parameters must be numbers ({err})") from err
        bad = [k for k, v in vals.items() if not np.isfinite(v)]
        if bad:
            raise DiagnoseError(f"{p}: extension {i} ({cls.name}): parameter(s) {bad} not finite")
        out.append((cls, vals))
    return out


def build_extensions(specs: list[tuple[type, dict[str, float]]], cfg: Any, n_samples: int,
                     normal: Any = (0.0, 0.0, 1.0)) -> list[Any]:
    """Fresh extension objects for one batch of n_samples (each keeps its own state)."""
    ctx = SimContext(g=float(cfg.planet.gravity), mass=float(cfg.mass.main_body),
                     normal=np.asarray(normal, dtype=float), n_samples=n_samples, cfg=cfg)
    return [cls(np.tile([params[prm.name] for prm in cls.params], (n_samples, 1)), ctx)  # type: ignore[attr-defined]
            for cls, params in specs]


def load_extensions(path: str | Path, cfg: Any, n_samples: int, normal: Any = (0.0, 0.0, 1.0)) -> list[Any]:
    """read_extensions + build_extensions."""
    return build_extensions(read_extensions(path), cfg, n_samples, normal)


def extensions_fingerprint(path: str | Path) -> dict[str, str]:
    """sha256 (16 hex) of the file and of the source of each plug-in's module (for resume checks)."""
    specs = read_extensions(path)
    out = {"file": hashlib.sha256(Path(path).read_bytes()).hexdigest()[:16]}
    for cls, _ in specs:
        try:
            src = inspect.getsource(inspect.getmodule(cls))  # type: ignore[arg-type]
        except (OSError, TypeError):
            src = ""
        out[f"{cls.__module__}:{cls.__qualname__}"] = hashlib.sha256(src.encode()).hexdigest()[:16]
    return out
