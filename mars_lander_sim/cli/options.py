"""The landing options shared by the subcommands, the one `--set` parser, output-path checks.

``add_landing_options(parser)`` adds one block (`--case`, one option per condition,
`--thrusters/--no-thrusters`, `--t-end`, `--config`, `--set`, `--site`, `--terrain`,
`--extensions`, `--campaign DIR --sample K`) with one set of defaults; ``landing_from_options``
turns the parsed options into a `LandingSpec` (core/landing_spec.py) through its one resolver.
`mars-lander land` and `mars-lander graph` use both; any subcommand may. ``parse_set`` is the
one parser of `--set KEY=VALUE` (values read as YAML scalars/lists).
``check_output_file`` and ``check_output_dir`` refuse, before any work is done, an output
that cannot be written (one line, nothing created or changed).
"""
from __future__ import annotations

import argparse
import os
import tempfile
from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import Any

from mars_lander_sim.common.errors import ConditionsError, ConfigError
from mars_lander_sim.core.conditions import CLI_FLAGS, FIELDS, UNITS
from mars_lander_sim.core.landing_spec import LandingSpec


def add_landing_options(parser: argparse.ArgumentParser, *, terrain_help: str | None = None,
                        campaign: bool = True) -> None:
    """The shared block of landing options (defaults None: "not given")."""
    parser.add_argument("--case", default=None, help="a named case of config/cases.yaml (e.g. table4-1, near-tip)")
    group = parser.add_argument_group("landing conditions (override the case's; paper Section 3.1)")
    for f in FIELDS:
        group.add_argument(CLI_FLAGS[f], dest=f, type=float, default=None,
                           metavar=UNITS[f].upper().replace("/", "_"), help=f"{f} in {UNITS[f]}")
    thr = parser.add_mutually_exclusive_group()
    thr.add_argument("--thrusters", dest="thrusters", action="store_true", default=None,
                     help="attitude thrusters on (default: the case's setting, else on)")
    thr.add_argument("--no-thrusters", dest="thrusters", action="store_false", help="attitude thrusters off")
    parser.add_argument("--t-end", type=float, default=None, metavar="S",
                        help="simulated time, s, in (0, 600] (default: the config's sim.t_end)")
    parser.add_argument("--config", default=None, help="lander config YAML (default config/lander.yaml)")
    parser.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                        help="override a lander-config field, e.g. --set sim.output_dt=0.01 (repeatable)")
    parser.add_argument("--site", type=float, nargs=2, default=None, metavar=("X", "Y"),
                        help="landing site, world m (default 0 0)")
    parser.add_argument("--terrain", default="plane",
                        help=terrain_help or "'plane' (slope from --alpha-s/--beta-s), 'flat', or a terrain "
                                             "file from `mars-lander terrain generate` (default: plane)")
    parser.add_argument("--extensions", default=None, metavar="FILE",
                        help="model_extensions.yaml of fitted terms to add to the model "
                             "(from `mars-lander diagnose --out`)")
    if campaign:
        parser.add_argument("--campaign", metavar="DIR",
                            help="re-run one sample of a campaign run directory (with --sample): its "
                                 "conditions, site, lander, extensions and t_end (explicit options win)")
        parser.add_argument("--sample", type=int, metavar="K", help="the campaign sample index to re-run")


def parse_set(items: Iterable[str] | None) -> dict[str, Any]:
    """``["a.b=1", "c=[1,2]"]`` -> ``{"a.b": 1, "c": [1, 2]}`` (values as YAML); ConfigError
    naming the item when it is not KEY=VALUE or its value is not YAML."""
    import yaml

    out: dict[str, Any] = {}
    for item in items or ():
        key, sep, value = str(item).partition("=")
        if not sep or not key.strip():
            raise ConfigError(f"--set expects KEY=VALUE, got {item!r}")
        try:
            out[key.strip()] = yaml.safe_load(value)
        except yaml.YAMLError as err:
            raise ConfigError(f"--set {item!r}: the value is not YAML ({' '.join(str(err).split())})") from err
    return out


def given_conditions(args: argparse.Namespace) -> dict[str, float]:
    """The conditions given explicitly on the command line."""
    return {f: getattr(args, f) for f in FIELDS if getattr(args, f, None) is not None}


def landing_from_options(args: argparse.Namespace, *, terrain: str | None = None,
                         site: Sequence[float] | None = None) -> tuple[LandingSpec, dict[str, Any] | None]:
    """(LandingSpec, the campaign sample's row or None) of the parsed landing options (the row
    of campaign.replay.sample_from_options: conditions, site_xy, terrain_file, ..., recorded).

    ``terrain``/``site``: what the subcommand puts in place of --terrain / a missing --site
    (e.g. graph's generated terrain: 'service', site 25 25).
    """
    values = given_conditions(args)
    t_end = getattr(args, "t_end", None)
    if t_end is not None and not (t_end > 0):
        raise ConditionsError(f"--t-end must be > 0 s, got {t_end:g}")
    user_site = tuple(args.site) if getattr(args, "site", None) else None
    if getattr(args, "campaign", None) is not None or getattr(args, "sample", None) is not None:
        from mars_lander_sim.campaign.replay import sample_from_options  # pyarrow: only when asked

        row = sample_from_options(args.campaign, args.sample, args.case, args.thrusters)
        spec = LandingSpec.from_campaign_row(
            row, conditions=values, overrides=parse_set(args.set), site=user_site, config=args.config,
            extensions=args.extensions, t_end=t_end, terrain=terrain, name=f"campaign sample {args.sample}")
        return spec, dict(row)
    if not args.case and "v_x" not in values:
        raise ConditionsError(f"give --case NAME or at least --v-x (see mars-lander {args.command} --help)")
    spec = LandingSpec.resolve(args.case, values, overrides=parse_set(args.set),
                               terrain=terrain or args.terrain,
                               site=user_site or (tuple(site) if site is not None else None),
                               thrusters=args.thrusters, config=args.config, extensions=args.extensions,
                               t_end=t_end)
    return spec, None


def check_output_file(path: str | Path, option: str, suffixes: Iterable[str] | None = None) -> Path:
    """Refuse (ConfigError, nothing created) an output file that cannot be written: unsupported
    suffix, missing or unwritable directory, a directory in its place."""
    p = Path(path)
    if p.is_dir():
        raise ConfigError(f"{option} {p} is a directory")
    if suffixes is not None:
        allowed = sorted({s.lower().lstrip(".") for s in suffixes})
        if p.suffix.lower().lstrip(".") not in allowed:
            raise ConfigError(f"{option} {p}: unsupported file type {p.suffix or '(none)'!r}; "
                              f"use one of {', '.join('.' + s for s in allowed)}")
    _check_writable_dir(p.parent if str(p.parent) else Path("."), option, p)
    return p


def check_output_dir(path: str | Path, option: str) -> Path:
    """Refuse (ConfigError) an output directory that exists and is not empty, is a file, or
    whose parent cannot be written; nothing is created."""
    p = Path(path)
    if p.exists() and not p.is_dir():
        raise ConfigError(f"{option} {p} is a file, not a directory")
    if p.is_dir():
        if any(p.iterdir()):
            raise ConfigError(f"{option} {p} is not empty; give a new or empty directory")
        _check_writable_dir(p, option, p)
        return p
    parent = p.parent
    while not parent.exists() and parent != parent.parent:
        parent = parent.parent
    _check_writable_dir(parent, option, p)
    return p


def _check_writable_dir(d: Path, option: str, target: Path) -> None:
    if not d.is_dir():
        raise ConfigError(f"{option} {target}: directory {d} does not exist")
    try:  # the real test (root ignores mode bits; read-only file systems do not)
        fd, probe = tempfile.mkstemp(dir=d, prefix=".mars-lander-probe-")
    except OSError as err:
        raise ConfigError(f"{option} {target}: cannot write in {d} ({err.strerror or err})") from err
    os.close(fd)
    os.unlink(probe)


def plot_suffixes() -> list[str]:
    """File types matplotlib can write (png, pdf, svg, ...)."""
    from matplotlib.figure import Figure

    return sorted(Figure().canvas.get_supported_filetypes())
