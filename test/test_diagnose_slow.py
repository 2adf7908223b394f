"""Blind end-to-end tests of the diagnosis on generated recordings (marker slow, ~2 min)."""
from __future__ import annotations

import json
import subprocess
import sys
from typing import Any

import numpy as np
import pytest
import yaml

from mars_lander_sim.ros import bagio
from mars_lander_sim.diagnose.corpus import generate
from mars_lander_sim.diagnose.fitting import Diagnoser
from mars_lander_sim.core.extensions.plugins import Param
from mars_lander_sim.diagnose.truth import StribeckStrutFriction, TruthEffect

pytestmark = pytest.mark.slow


class TetherSnag(TruthEffect):
    """A rig tether snags: a horizontal pull F = P e_x (world, N) from 50 ms to 150 ms after first contact.

    Not in the candidate library: the diagnosis must call it unexplained and locate it.
    """

    name = "tether_snag"
    answer = "unexplained"
    params = (Param("P", "N", 500.0, 700.0, 600.0),)

    def body_wrench(self, t: float, s: dict[str, Any]) -> tuple[np.ndarray, np.ndarray]:
        tc = np.asarray(s["t_contact"], dtype=float)
        on = (t >= tc + 0.05) & (t < tc + 0.15)
        F = np.zeros((self.ctx.n_samples, 3))
        F[:, 0] = np.where(on, self.p("P"), 0.0)
        self.log(t, np.abs(F[:, 0]))
        return F, np.zeros_like(F)


@pytest.fixture(scope="module")
def friction_corpus(tmp_path_factory: pytest.TempPathFactory) -> tuple[Any, dict[str, Any]]:
    out = tmp_path_factory.mktemp("fric")
    key = yaml.safe_load(generate(2, 11, out, effects=[StribeckStrutFriction]).read_text())
    return out, key


def test_no_trace_of_the_answer_in_the_bags(friction_corpus) -> None:
    out, key = friction_corpus
    clean, hidden = (out / r["bag"] for r in key["recordings"])
    assert key["recordings"][0]["answer"] == "none" and key["recordings"][1]["answer"] == "strut_friction"
    with bagio.BagReader(clean) as a, bagio.BagReader(hidden) as b:
        assert a.topics == b.topics
        sa = yaml.safe_load(next(m for _t, _n, m in a.messages(["/rig/setup"])).data)
        sb = yaml.safe_load(next(m for _t, _n, m in b.messages(["/rig/setup"])).data)
    assert sa.keys() == sb.keys() and "friction" not in json.dumps(sb)
    assert not any((out / "bags").rglob("key*")), "the key must sit outside the bags"


#: s, a hang guard for the tests that run two full diagnoses in process (pytest.ini's 120 s is one
#: diagnosis's budget): on the AMD EPYC of sessions 12-13 a diagnosis takes 30-90 CPU s, and session
#: 13's slow run stopped both at 120 s (timeouts, not assertions)
TWO_DIAGNOSES_S = 600


@pytest.mark.timeout(TWO_DIAGNOSES_S)
def test_clean_is_clean_and_friction_is_named(friction_corpus) -> None:
    out, key = friction_corpus
    d0 = Diagnoser().fit(out / key["recordings"][0]["bag"])
    assert d0.verdict_ == "none", d0.report()
    e = key["recordings"][1]
    d1 = Diagnoser().fit(out / e["bag"])
    assert d1.verdict_ == "named" and d1.best_["name"] == "strut_friction"
    assert d1.residual_reduction() > 0.5
    assert abs(d1.onset_ - e["onset_recording_s"]) < 0.03
    assert all(np.isfinite(v) for v in d1.best_["param_std"].values())


def test_effect_outside_the_library_is_unexplained_and_located(tmp_path) -> None:
    key = yaml.safe_load(generate(2, 5, tmp_path, effects=[TetherSnag]).read_text())
    e = key["recordings"][1]
    d = Diagnoser().fit(tmp_path / e["bag"])
    assert d.verdict_ == "unexplained", d.report()
    w0, w1 = d.window_
    assert w0 <= e["onset_recording_s"] + 0.05 and w1 >= e["onset_recording_s"] + 0.1  # the pull lasts 0.1 s
    assert d.sparse_ is not None and "share_out_of_sample" in d.sparse_
    assert (d.sparse_["status"] == "proposed") == (d.sparse_["share_out_of_sample"] >= 0.5)
    assert "No candidate of the library explains it" in d.report()


def test_cli_json_out_and_clear_errors(friction_corpus, tmp_path) -> None:
    out, key = friction_corpus
    bag = out / key["recordings"][1]["bag"]
    before = sorted(p.name for p in bag.iterdir())
    cmd = [sys.executable, "-m", "mars_lander_sim.cli.main"]
    res = subprocess.run(cmd + ["diagnose", str(bag), "--json", "--out", str(tmp_path / "o")],
                         capture_output=True, text=True, timeout=600)
    assert res.returncode == 0, res.stderr
    verdict = json.loads(res.stdout)
    assert verdict["verdict"] == "strut_friction" and verdict["onset_s"] is not None
    assert isinstance(verdict["alternatives"], list) and verdict["onset_located_s"] >= verdict["onset_s"]
    assert (tmp_path / "o" / "improved_lander.yaml").is_file() and (tmp_path / "o" / "residuals.png").is_file()
    assert sorted(p.name for p in bag.iterdir()) == before
    res = subprocess.run(cmd + ["diagnose", str(bag), "--out", str(bag / "x")], capture_output=True, text=True, timeout=600)
    assert res.returncode == 2 and "never writes into its input" in res.stderr
    res = subprocess.run(cmd + ["diagnose", str(tmp_path / "nope")], capture_output=True, text=True, timeout=60)
    assert res.returncode == 2 and res.stderr.strip().count("\n") == 0 and "bag not found" in res.stderr


class FixedStribeck(StribeckStrutFriction):
    """The same rig twice: Stribeck friction with fixed parameters (F_c 800 N, c_v 2000 N s/m)."""

    name = "fixed_stribeck"

    @classmethod
    def draw(cls, rng: np.random.Generator) -> np.ndarray:
        return np.array([800.0, 2000.0])


def test_fit_on_one_recording_check_on_another(tmp_path) -> None:
    key = yaml.safe_load(generate(4, 21, tmp_path, effects=[FixedStribeck]).read_text())
    a, b = (tmp_path / r["bag"] for r in key["recordings"][1::2])
    d = Diagnoser().fit(a)
    assert d.best_["name"] == "strut_friction"
    check = d.check(b)
    assert check["improvement"] > 0.8, check


def test_flight_profile_clean_recording_and_imu_conditions(tmp_path) -> None:
    """Flight profile (IMU 200 Hz + touchdown switches, no position sensor): the corpus gives the
    IMU its noise and bias, the attitude comes from the IMU's estimate, the rates from its gyros,
    and a clean recording is clean."""
    from mars_lander_sim.diagnose.profiles import FLIGHT

    key = yaml.safe_load(generate(1, 3, tmp_path, profile=FLIGHT).read_text())
    e = key["recordings"][0]
    d = Diagnoser().fit(tmp_path / e["bag"])
    assert d.verdict_ == "none", d.report()
    assert float(np.max(d.alignment_.sigma["imu"][3:6])) > 0.001  # the gyro noise is there (0.002 rad/s)
    for k in ("theta_x_deg", "theta_y_deg", "theta_z_deg"):
        assert abs(d.conditions_[k] - e["conditions"][k]) < 0.25, k  # log sheet: 0.3 deg
    for k in ("omega_x_dps", "omega_y_dps", "omega_z_dps"):
        assert abs(d.conditions_[k] - e["conditions"][k]) < 0.25, k


def _write_csv(rec: Any, path: Any, decimals: int = 6) -> None:
    """The recording as the import's CSV, every value rounded at 10^-decimals (time kept at 1 ns)."""
    from mars_lander_sim.diagnose.csv_import import csv_columns

    cols = csv_columns(rec.profile)
    names = [n for n in rec.profile.channels if n in rec.channels]
    rows: dict[float, dict[str, str]] = {}
    for name in names:
        d = rec.channels[name]
        vals = np.column_stack([d.raw[k] for k in d.raw])
        for i, t in enumerate(d.t):
            row = rows.setdefault(round(float(t), 9), {})
            for c, v in zip(cols[name], vals[i]):
                row[c] = f"{round(float(v), decimals):.{decimals}f}"
    head = ["t"] + [c for n in names for c in cols[n]]
    lines = [",".join(head)]
    for t in sorted(rows):
        lines.append(",".join([f"{t:.9f}"] + [rows[t].get(c, "") for c in head[1:]]))
    path.write_text("\n".join(lines) + "\n")


@pytest.mark.timeout(TWO_DIAGNOSES_S)
def test_rounding_the_input_at_1e6_keeps_verdict_and_parameters(friction_corpus, tmp_path) -> None:
    """Issue 16: re-importing a recording through CSV at 1e-6 moved a friction fit from F_c 2964 N
    to 1088 N. Global stage + least_squares from several starts: the same verdict, the scored
    friction F(1 m/s) within 3 %, the chi^2 within 20 % (measured at commit b6a293b: 11.6 %, the
    rounded import moves the condition estimate a little; the issue's case was 29x)."""
    from mars_lander_sim.diagnose.csv_import import import_csv
    from mars_lander_sim.diagnose.recording import read_bag

    out, key = friction_corpus
    bag = out / key["recordings"][1]["bag"]
    rec = read_bag(bag)
    _write_csv(rec, tmp_path / "r.csv")
    (tmp_path / "setup.yaml").write_text(yaml.safe_dump(rec.setup))
    import_csv(tmp_path / "r.csv", tmp_path / "bag", rec.profile.name, tmp_path / "setup.yaml")
    a, b = Diagnoser().fit(bag), Diagnoser().fit(tmp_path / "bag")
    assert a.verdict_ == b.verdict_ == "named" and a.best_["name"] == b.best_["name"] == "strut_friction"
    fa = a.best_["params"]["F_c"] + a.best_["params"]["c_v"]
    fb = b.best_["params"]["F_c"] + b.best_["params"]["c_v"]
    assert abs(fa - fb) <= 0.03 * fa, (a.best_["params"], b.best_["params"])
    assert abs(a.best_["chi2"] - b.best_["chi2"]) <= 0.2 * a.best_["chi2"], (a.best_["chi2"], b.best_["chi2"])
    for p in ("F_c", "c_v"):  # each parameter within 3 of the two fits' combined sigma (localfit.robust_cov;
        # measured at 00a39fa: F_c 280.8 / 300.8 N against a combined 10.1 N, 2.0 sigma)
        sa, sb = a.best_["param_std"][p], b.best_["param_std"][p]
        assert abs(a.best_["params"][p] - b.best_["params"][p]) <= 3 * np.hypot(sa, sb), (p, a.best_, b.best_)
    print("rounding:", a.best_["params"], b.best_["params"], a.best_["chi2"], b.best_["chi2"])
    assert json.loads(json.dumps(b.to_dict(), allow_nan=False))["params"].keys() == {"F_c", "c_v"}
