"""scripts/predictability.py: the model's own sensitivity to a tiny change of the touchdown conditions.

On level ground a relative 1e-6 change of v_x stays far below the drop rig's pose noise over the
whole 1 s record; on the 8-degree slope of seed 73's clean rec_000 (a clean false alarm of the
diagnosis, session 18) it departs by more than the noise within the record: the landing is chaotic
there (docs/diagnose.md, "Predictability, session 18"). Slow: three 1 s samples at 1.25e-5 s each.
"""
from __future__ import annotations

import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "scripts"))

import predictability as P  # noqa: E402

#: the true conditions of generate(12, 73) rec_000 (its key.yaml), an 8-degree slope
SLOPE_73_0 = {"alpha_s_deg": 8.0, "beta_s_deg": 206.26281651002122, "v_h": 0.9464303656162826,
              "beta_v_deg": 165.80462497586055, "v_x": 2.7803489002952535, "theta_x_deg": 45.03716995223615,
              "theta_y_deg": -0.15366002946822968, "theta_z_deg": 0.2107213659069597,
              "omega_x_dps": 0.14808356211648496, "omega_y_dps": 0.30835782534399875, "omega_z_dps": 0.54127973271442}


def test_a_corpus_without_key_is_one_line_exit_2(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert P.main([str(tmp_path)]) == 2
    assert capsys.readouterr().err.strip() == f"predictability: no key.yaml in {tmp_path}"


@pytest.mark.parametrize("bad", ["x", "5e-5/", "0", "1e-5/2e-4/3", "nan"])
def test_a_malformed_step_is_one_line_exit_2(bad: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    (tmp_path / "key.yaml").write_text("recordings: []\n")
    assert P.main([str(tmp_path), "--steps", bad]) == 2
    err = capsys.readouterr().err.strip()
    assert err == f"predictability: --steps: {bad!r} is not DT or DT/DT_AFTER with positive steps in s"


@pytest.mark.slow
@pytest.mark.timeout(1800)
def test_level_ground_is_predictable_and_the_slope_is_not() -> None:
    from mars_lander_sim.core.config import load_lander_config
    from mars_lander_sim.diagnose.corpus import DT_TRUTH, ENVIRONMENT, SIM_SPAN
    from mars_lander_sim.diagnose.simchannels import rig_config

    cfg = rig_config(load_lander_config(), {"environment": ENVIRONMENT}, DT_TRUTH, 5e-4, SIM_SPAN)
    level = P.one({**SLOPE_73_0, "alpha_s_deg": 0.0, "beta_s_deg": 0.0}, cfg)
    slope = P.one(SLOPE_73_0, cfg)
    assert level["copies"]["1e-06"]["horizon_s"] is None
    assert max(w["com_mm"] for w in level["copies"]["1e-06"]["windows"]) < 0.1 * P.POSE_NOISE_M * 1e3
    h = slope["copies"]["1e-06"]["horizon_s"]
    assert h is not None and 0.3 < h < 1.0
