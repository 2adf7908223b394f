"""Model extensions through the graph: dynamics_node loads the spec's extensions file, and the
graph gives the in-process `land --extensions` landing (issue 12: one landing, resolved once)."""
from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from mars_lander_sim.cli.main import main
from mars_lander_sim.core.extensions.extfile import extension_entry, write_extensions
from mars_lander_sim.diagnose.candidates import candidate_library

pytestmark = pytest.mark.ros


def test_graph_with_extensions_equals_land(tmp_path: Path, ros_env: dict[str, str], capsys) -> None:
    ext = write_extensions(tmp_path / "model_extensions.yaml",
                           [extension_entry(candidate_library()["strut_friction"], {"F_c": 400.0, "c_v": 0.0})])
    argv = ["--case", "near-tip", "--t-end", "1.0"]
    assert main(["land", *argv, "--json"]) == 0
    plain = json.loads(capsys.readouterr().out)["observations"]
    assert main(["land", *argv, "--extensions", str(ext), "--json"]) == 0
    want = json.loads(capsys.readouterr().out)["observations"]
    assert want["d_s_max_m"] != pytest.approx(plain["d_s_max_m"], rel=1e-3)  # the term matters
    res = subprocess.run([sys.executable, "-m", "mars_lander_sim.cli.main", "graph", *argv, "--extensions",
                          str(ext), "--record", str(tmp_path / "rec"), "--json"],
                         env=ros_env, capture_output=True, text=True, timeout=150)
    assert res.returncode == 0, res.stderr[-2000:]
    got = json.loads(res.stdout)["observations"]
    for key, value in want.items():
        assert got[key] == pytest.approx(value, rel=1e-9, abs=1e-12), key
