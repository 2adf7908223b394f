"""The `mars-lander` command skeleton: subcommand discovery, --help everywhere, error policy."""
from __future__ import annotations

import argparse
import subprocess
import sys

import pytest

from mars_lander_gnc.errors import GncError
from mars_lander_sim.cli import main as cli
from mars_lander_sim.common.errors import ConfigError, LanderError
from mars_lander_terrain.errors import TerrainError


def _subcommands() -> dict[str, argparse.ArgumentParser]:
    parser = cli.build_parser()
    action = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    return dict(action.choices)


def test_every_cmd_module_is_a_subcommand() -> None:
    modules = cli._subcommand_modules()
    assert "cmd_version" in modules
    names = _subcommands()
    assert "version" in names
    assert len(names) >= len(modules)  # each module registers at least one subcommand


@pytest.mark.parametrize("name", sorted(_subcommands()))
def test_every_subcommand_has_help(name: str, capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as exc:
        cli.main([name, "--help"])
    assert exc.value.code == 0
    assert f"usage: mars-lander {name}" in capsys.readouterr().out


def test_version_prints_package_and_ros(capsys: pytest.CaptureFixture[str]) -> None:
    assert cli.main(["version"]) == 0
    out = capsys.readouterr().out
    assert "mars_lander: 0.1.0" in out
    assert "rclpy: " in out


def test_no_subcommand_prints_help_and_exits_2(capsys: pytest.CaptureFixture[str]) -> None:
    assert cli.main([]) == 2
    assert "usage: mars-lander" in capsys.readouterr().out


def _parser_raising(err: BaseException) -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="mars-lander")
    sub = parser.add_subparsers()

    def run(args: argparse.Namespace) -> int:
        raise err

    sub.add_parser("boom").set_defaults(func=run)
    return parser


@pytest.mark.parametrize("err", [ConfigError("lander.yaml: field mass_kg: must be > 0\n  (got -1)"),
                                 TerrainError("no such preset 'x'"), GncError("gains: missing")])
def test_package_errors_are_one_line_exit_2(err: Exception, monkeypatch: pytest.MonkeyPatch,
                                            capsys: pytest.CaptureFixture[str]) -> None:
    monkeypatch.setattr(cli, "build_parser", lambda: _parser_raising(err))
    assert cli.main(["boom"]) == 2
    err_text = capsys.readouterr().err
    assert err_text.count("\n") == 1
    assert err_text == f"mars-lander: error: {' '.join(str(err).split())}\n"


def test_other_errors_are_not_swallowed(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(cli, "build_parser", lambda: _parser_raising(ZeroDivisionError("bug")))
    with pytest.raises(ZeroDivisionError, match="bug"):
        cli.main(["boom"])


def test_console_script_error_exit_code() -> None:
    """Through the real entry point: a bad option is argparse's usage error, exit 2."""
    result = subprocess.run([sys.executable, "-m", "mars_lander_sim.cli.main", "version",
                             "--no-such-option"], capture_output=True, text=True, timeout=60)
    assert result.returncode == 2
    assert "unrecognized arguments: --no-such-option" in result.stderr
    assert issubclass(ConfigError, LanderError)


def test_graph_reserves_a_free_ros_domain_id_unless_one_is_given(monkeypatch: pytest.MonkeyPatch) -> None:
    from mars_lander_sim.cli import cmd_graph

    first, held = cmd_graph.reserve_domain_id()
    try:
        assert 1 <= first <= 100
        second, other = cmd_graph.reserve_domain_id(first)  # searched from `first`, which is held
        other.close()
        assert second == first % 100 + 1
        monkeypatch.delenv("ROS_DOMAIN_ID", raising=False)
        domain, sock = cmd_graph._graph_domain(None)
        assert sock is not None and domain is not None and domain != first
        sock.close()
        assert cmd_graph._graph_domain(7) == (7, None)  # --domain-id: as given
        monkeypatch.setenv("ROS_DOMAIN_ID", "42")
        assert cmd_graph._graph_domain(None) == (None, None)  # the environment's: graph.py uses it
    finally:
        held.close()


def test_graph_names_the_case_of_no_free_domain_id(monkeypatch: pytest.MonkeyPatch) -> None:
    import socket

    from mars_lander_sim.cli import cmd_graph

    def bound(self: socket.socket, address: object) -> None:
        raise OSError("address in use")

    monkeypatch.setattr(socket.socket, "bind", bound)
    with pytest.raises(LanderError, match="no free ROS_DOMAIN_ID in 1..100"):
        cmd_graph.reserve_domain_id()


def test_graph_ends_without_teardown_only_as_the_command(monkeypatch: pytest.MonkeyPatch) -> None:
    from mars_lander_sim.cli import cmd_graph

    assert not cmd_graph._started_as_the_cli()  # pytest: main() returns, the process lives on
    cmd_graph._end_now(0)
    monkeypatch.setattr(sys, "argv", ["/some/bin/mars-lander", "graph"])
    assert cmd_graph._started_as_the_cli()
    code = ("import sys; from mars_lander_sim.cli import cmd_graph; sys.argv = ['mars-lander']\n"
            "print('written before the end', end='')\n"
            "import atexit; atexit.register(lambda: print('teardown ran'))\n"
            "cmd_graph._end_now(3)\n"
            "print('not reached')\n")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert done.returncode == 3 and done.stdout == "written before the end"


@pytest.mark.parametrize("argv", [["diagnose", "rec.mcap", "--workers", "0"],
                                  ["campaign", "--out", "never_made", "--workers", "-1"],
                                  ["calibrate", "paired", "--out", "never_made", "--workers", "two"]])
def test_a_process_count_below_one_is_one_line_exit_2(argv: list[str], capsys: pytest.CaptureFixture[str],
                                                       tmp_path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.chdir(tmp_path)
    with pytest.raises(SystemExit) as exc:
        cli.main(argv)
    assert exc.value.code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith(f"mars-lander {argv[0]}: error: argument --workers: ")
    assert not (tmp_path / "never_made").exists()
