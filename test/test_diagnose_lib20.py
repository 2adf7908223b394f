"""Check 4's numerics clause (diagnose/hookstep.py, session 20): a pre-onset rise is re-judged at half
the hook interval and refuses only where it stays. Fast: synthetic residual vectors, no simulation
(the clause on a real recording: test_diagnose_lib20_slow.py)."""
from __future__ import annotations

from types import SimpleNamespace as NS

import numpy as np
import pytest

from mars_lander_sim.diagnose import hookstep, timeholdout, zvector


def _vectors() -> tuple[np.ndarray, np.ndarray, list[str]]:
    rng = np.random.default_rng(20)
    t = np.tile(np.arange(300.0 - 0.01, 300.4, 1e-3), 2)
    groups = ["strokes leg 1"] * (t.size // 2) + ["accel"] * (t.size // 2)
    return t, rng.normal(size=t.size), groups


def _diagnoser(t: np.ndarray, z0: np.ndarray, groups: list[str]) -> NS:
    from mars_lander_sim.diagnose.candidates import MassError
    from mars_lander_sim.diagnose.sensors import STRUT_FRICTION_LEG, AccelBiasDrift

    lib = {"strut_friction_leg1": STRUT_FRICTION_LEG[0], "mass_error": MassError,
           "accel_bias_drift": AccelBiasDrift}
    return NS(onset_located_=300.1, alignment_=NS(t_touch_rec=300.0), _z_nominal=z0, _zbasis=lambda: None,
              cfg_run_=NS(sim=NS(output_dt=5e-4)),
              library_=lib, config_form_=set(), fit_state_={}, _zsignals=lambda: [
                  ("strokes", "stroke_1_1") if g == "strokes leg 1" else ("accel", "f_x") for g in groups])


def _check4(d: NS, z_term: np.ndarray) -> dict:
    """Check 4 as acceptance.acceptance runs it: timeholdout.before_onset, then the clause."""
    out = timeholdout.before_onset(d, z_term, "strut_friction_leg1", np.zeros(2))
    hookstep.rejudge_holdout(d, out, "strut_friction_leg1", np.zeros(2))
    return out


def test_only_terms_with_hooks_held_over_an_interval_are_rejudged() -> None:
    """A leg's strut friction acts through a hook held over the output interval: re-judged; a sensor-only
    term (a drift on the accelerometer) and a term fitted in its exact config form are not."""
    t, z0, groups = _vectors()
    d = _diagnoser(t, z0, groups)
    assert hookstep.applies(d, "strut_friction_leg1")
    assert hookstep.applies(d, "mass_error")
    assert not hookstep.applies(d, "accel_bias_drift")
    d.config_form_ = {"mass_error"}
    assert not hookstep.applies(d, "mass_error")


def test_refined_config_halves_the_hook_interval_in_whole_steps() -> None:
    """The diagnosis' run config (0.5 ms output, 5e-5 s impact step, 5e-4 s after) becomes 0.25 ms output
    with 5 impact steps and one step after the impact per interval; the rest of the config is kept."""
    from mars_lander_sim.core.config import load_lander_config
    from mars_lander_sim.diagnose.simchannels import rig_config

    cfg = rig_config(load_lander_config(), {}, 5e-5, 5e-4, 1.2, 5e-4)
    d = NS(cfg_run_=cfg, recording_=NS(setup={}))
    fine = hookstep.refined_config(d)
    assert fine.sim.output_dt == pytest.approx(2.5e-4)
    assert fine.sim.dt_impact == pytest.approx(5e-5)
    assert fine.sim.dt == pytest.approx(2.5e-4)
    assert fine.sim.t_end == pytest.approx(1.2)
    assert fine.mass.main_body == cfg.mass.main_body


def test_a_rise_that_vanishes_at_the_finer_interval_no_longer_refuses(monkeypatch) -> None:
    """A term spoiling leg 1's strokes before the onset by 1.5 floors fails check 4 (as before); when the
    same pair simulated at half the interval shows no rise (a numerical artefact) it passes, with the
    refined rows reported; when the rise stays there it still fails; with the clause off, as before."""
    t, noise, groups = _vectors()
    leg1 = np.array([g == "strokes leg 1" for g in groups])
    z0 = noise + np.where(leg1 & (t >= 300.1), 20.0, 0.0)
    early = np.where(leg1 & (t >= 300.0) & (t < 300.1), 1.5, 0.0)
    z_term = noise - early
    d = _diagnoser(t, z0, groups)
    monkeypatch.setattr(zvector, "ztimes", lambda d: t)
    monkeypatch.setattr(timeholdout, "_refit_after", lambda *a: None)
    monkeypatch.setattr(hookstep, "refined_z", lambda d, name, theta: (z0, noise.copy()))  # the rise vanishes
    out = _check4(d, z_term)
    assert out["ok"] and out["worse"] == []
    assert out["refined"]["still_worse"] == [] and [r["group"] for r in out["refined"]["groups"]] == ["strokes leg 1"]
    monkeypatch.setattr(hookstep, "refined_z", lambda d, name, theta: (z0, z_term))  # the rise stays
    out = _check4(d, z_term)
    assert not out["ok"] and [w["group"] for w in out["worse"]] == ["strokes leg 1"]
    assert out["refined"]["still_worse"] == ["strokes leg 1"]
    monkeypatch.setattr(hookstep, "refined_z", lambda d, name, theta: (z0, noise.copy()))
    monkeypatch.setattr(hookstep, "ENABLED", False)
    out = _check4(d, z_term)
    assert not out["ok"] and "refined" not in out


def test_a_group_only_the_finer_interval_finds_worse_does_not_refuse(monkeypatch) -> None:
    """The clause can only lift a refusal: a group check 4 passed at the diagnosis' interval is not
    judged again (the accelerometer spoiled only at the finer interval stays out of ``worse``)."""
    t, noise, groups = _vectors()
    acc = np.array([g == "accel" for g in groups])
    leg1 = ~acc
    z0 = noise + np.where(leg1 & (t >= 300.1), 20.0, 0.0)
    z_term = noise - np.where(leg1 & (t >= 300.0) & (t < 300.1), 1.5, 0.0)
    d = _diagnoser(t, z0, groups)
    monkeypatch.setattr(zvector, "ztimes", lambda d: t)
    monkeypatch.setattr(timeholdout, "_refit_after", lambda *a: None)
    z_fine = noise - np.where(acc & (t >= 300.0) & (t < 300.1), 1.5, 0.0)
    monkeypatch.setattr(hookstep, "refined_z", lambda d, name, theta: (z0, z_fine))
    out = _check4(d, z_term)
    assert out["ok"] and out["refined"]["still_worse"] == []
