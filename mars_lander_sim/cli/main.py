"""The `mars-lander` command: one argparse parser, one module per subcommand.

Every module `mars_lander_sim/cli/cmd_<name>.py` is imported automatically; each defines
`register(subparsers) -> None`, which adds its subcommand with `set_defaults(func=run)`,
where `run(args) -> int` is the exit code. Errors of the three package bases (LanderError,
TerrainError, GncError) are printed as one line `mars-lander: error: ...` and exit 2.
"""
from __future__ import annotations

import argparse
import importlib
import pkgutil
import sys
from collections.abc import Sequence

PROG = "mars-lander"
EXIT_USER_ERROR = 2


def _error_bases() -> tuple[type[BaseException], ...]:
    """The package base errors that exist (imported lazily, so a missing one is no failure)."""
    bases: list[type[BaseException]] = []
    for module_name, class_name in (("mars_lander_sim.common.errors", "LanderError"),
                                    ("mars_lander_terrain.errors", "TerrainError"),
                                    ("mars_lander_gnc.errors", "GncError")):
        try:
            module = importlib.import_module(module_name)
        except ImportError:
            continue
        base = getattr(module, class_name, None)
        if isinstance(base, type) and issubclass(base, BaseException):
            bases.append(base)
    return tuple(bases)


def _subcommand_modules() -> list[str]:
    """Names of the cmd_*.py modules beside this file, sorted."""
    package = importlib.import_module(__package__ or "mars_lander_sim.cli")
    return sorted(info.name for info in pkgutil.iter_modules(package.__path__)
                  if info.name.startswith("cmd_"))


def build_parser() -> argparse.ArgumentParser:
    """The full parser, with every subcommand registered."""
    parser = argparse.ArgumentParser(
        prog=PROG,
        description="Touchdown stability of a four-legged Mars lander (Dong et al. 2022): "
                    "landings, terrain, Monte Carlo campaigns, ROS 2 graph, diagnosis.")
    subparsers = parser.add_subparsers(dest="command", metavar="COMMAND")
    package = __package__ or "mars_lander_sim.cli"
    for name in _subcommand_modules():
        module = importlib.import_module(f"{package}.{name}")
        register = getattr(module, "register", None)
        if not callable(register):
            raise RuntimeError(f"{package}.{name} has no register(subparsers) function")
        register(subparsers)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of `mars-lander`; returns the exit code (0 ok, 2 user error)."""
    bases = _error_bases()
    try:
        parser = build_parser()
        args = parser.parse_args(argv)
        func = getattr(args, "func", None)
        if func is None:
            parser.print_help()
            return EXIT_USER_ERROR
        return int(func(args) or 0)
    except bases as err:  # one clear line for the errors the packages name
        message = " ".join(str(err).split()) or type(err).__name__
        print(f"{PROG}: error: {message}", file=sys.stderr)
        return EXIT_USER_ERROR
    except KeyboardInterrupt:
        print(f"{PROG}: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
