"""The `mars-lander` command: one argparse parser, one module per subcommand.

Every module `mars_lander_sim/cli/cmd_<name>.py` is found automatically; each defines
`register(subparsers) -> None`, which adds its subcommand with `set_defaults(func=run)`,
where `run(args) -> int` is the exit code. Start-up is lazy: only the module of the subcommand
asked for is imported; `mars-lander --help` lists the subcommands from their
`subparsers.add_parser("name", help=...)` declarations without importing any. Errors of the three package bases (LanderError,
TerrainError, GncError) are printed as one line `mars-lander: error: ...` and exit 2.
"""
from __future__ import annotations

import argparse
import ast
import importlib
import os
import pkgutil
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any, NoReturn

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


def _declared_commands(module: str) -> list[tuple[str, str]] | None:
    """(name, help) of the `subparsers.add_parser("name", help=...)` calls in a cmd module's
    source, read without importing it (the modules import the physics, seconds of start-up);
    None if the source cannot be read or declares none (then the module is imported)."""
    package = importlib.import_module(__package__ or "mars_lander_sim.cli")
    path = Path(package.__path__[0]) / f"{module}.py"
    try:
        tree = ast.parse(path.read_text(encoding="utf-8"))
    except (OSError, SyntaxError):
        return None
    found = []
    for node in ast.walk(tree):
        if (isinstance(node, ast.Call) and isinstance(node.func, ast.Attribute) and node.func.attr == "add_parser"
                and isinstance(node.func.value, ast.Name) and node.func.value.id == "subparsers"
                and node.args and isinstance(node.args[0], ast.Constant) and isinstance(node.args[0].value, str)):
            help_kw = [k.value for k in node.keywords if k.arg == "help"]
            text = help_kw[0].value if help_kw and isinstance(help_kw[0], ast.Constant) else None
            found.append((node.args[0].value, text if isinstance(text, str) else ""))
    return found or None


def _register(subparsers: Any, module: str) -> None:
    package = __package__ or "mars_lander_sim.cli"
    mod = importlib.import_module(f"{package}.{module}")
    register = getattr(mod, "register", None)
    if not callable(register):
        raise RuntimeError(f"{package}.{module} has no register(subparsers) function")
    register(subparsers)


class OneLineParser(argparse.ArgumentParser):
    """An argparse parser whose usage errors are one line (`mars-lander land: error: ... (see
    --help)`, exit 2) instead of the usage block plus the error; subcommands inherit it."""

    def error(self, message: str) -> NoReturn:
        self.exit(EXIT_USER_ERROR, f"{self.prog}: error: {' '.join(message.split())} (see {self.prog} --help)\n")


def _new_parser() -> tuple[argparse.ArgumentParser, Any]:
    parser = OneLineParser(
        prog=PROG,
        description="Touchdown stability of a four-legged Mars lander (Dong et al. 2022): "
                    "landings, terrain, Monte Carlo campaigns, ROS 2 graph, diagnosis.")
    return parser, parser.add_subparsers(dest="command", metavar="COMMAND")


#: the arguments `main` is parsing (None outside main: build_parser() gives the full parser)
_REQUESTED: list[str] | None = None


def build_parser(argv: Sequence[str] | None = None) -> argparse.ArgumentParser:
    """The parser. With argv (default: the arguments `main` is parsing) naming a subcommand,
    only that subcommand's module is imported and registered (lazy start-up); otherwise (help,
    no command, an unknown one) every subcommand is listed from its declaration in the source,
    without importing it. Outside main and without argv: every module imported and registered."""
    argv = _REQUESTED if argv is None else argv
    parser, subparsers = _new_parser()
    modules = _subcommand_modules()
    if argv is None:
        for name in modules:
            _register(subparsers, name)
        return parser
    declared = {m: _declared_commands(m) for m in modules}
    command = next((a for a in argv if not a.startswith("-")), None)
    owner = [m for m, cmds in declared.items() if cmds and command in [c for c, _ in cmds]]
    if owner:
        _register(subparsers, owner[0])
        return parser
    for module, cmds in declared.items():
        if cmds is None:
            _register(subparsers, module)  # cannot tell its names without importing it
        else:
            for name, text in cmds:
                subparsers.add_parser(name, help=text)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of `mars-lander`; returns the exit code (0 ok, 2 user error)."""
    # numpy's huge-page advice stalls on this machine kind's THP defrag (docs/performance.md,
    # "The campaign pipeline"); read by numpy when a subcommand first imports it
    os.environ.setdefault("NUMPY_MADVISE_HUGEPAGE", "0")
    bases = _error_bases()
    try:
        global _REQUESTED
        arg_list = list(sys.argv[1:] if argv is None else argv)
        _REQUESTED = arg_list
        try:
            parser = build_parser()
        finally:
            _REQUESTED = None
        args = parser.parse_args(arg_list)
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
