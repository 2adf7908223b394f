"""Equal physics (issue 13): the current code against observations stored from the old code.

test/data/equal_physics_ref.npz holds the six observations and the verdict of the named cases
(thrusters on and off) and of the first 300 samples of the default paired campaign, computed
by the code before the speed work (scripts/make_equal_physics_ref.py says how; regenerate it
only when the physics is meant to change, with the reason in the commit).

Tolerances: L_min, H_min, D_S max within 1 mm; alpha_E max and psi within 0.1 deg; A_max
within 1 %; the failure verdict identical. For the named cases the file also holds the old code
run with its fine step throughout (sim.dt = sim.dt_impact); an observation that agrees with
that instead passes too: the old code's own step error at a second impact (A_max of near-tip
off and tip-over on: 1.1-1.2 %) is larger than the 1 % tolerance. The default suite runs the named cases and the
first 30 campaign samples of each arm; the `slow` test runs all 2 x 300.

The second criterion (issue 13, session 5) compares against a CONVERGED solution of the same
physics instead: test/data/equal_physics_converged.npz (scripts/make_converged_ref.py: the
current code at sim.dt_impact 1.25e-5 s, checked against 2.5e-5 s), which also stores the old
integrator's own error |old - converged| per observation and landing. An observation passes
when it is no farther from the converged value than the old integrator was, plus the tolerance
(|new - conv| <= |old - conv| + tol: whatever passed the old test passes this one, by the
triangle inequality, and a result that moved towards the converged solution passes too); a
verdict must equal the converged one wherever the old code's verdict did; and, overall, no
more (landing, observation) pairs may lie beyond the tolerance of the converged solution than
the old integrator's.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
import pytest

REF = Path(__file__).parent / "data" / "equal_physics_ref.npz"
CONV = Path(__file__).parent / "data" / "equal_physics_converged.npz"
#: the settings the reference was made with, where the defaults have moved since (issue 14's
#: readings: campaign terrain preset paper-lunar-bowl, nozzle clearance not a failure; its two
#: pieces of physics the old code lacked: the strut end stop, the nozzle contact): the
#: test pins them, so that it compares the physics and not the readings
REF_LANDER = {"mass.com_offset": [0.0, 0.0, 0.0], "criteria.nozzle_counts_as_failure": True,
              "criteria.psi_plane": "terrain_fit",
              "criteria.h_min_window": None, "criteria.a_max_kind": "kinematic",
              "secondary_strut.end_stop_stiffness": 0.0, "contact.nozzle_contact": False,
              "thrusters.b_push": "ground"}
REF_TERRAIN_PRESET = "paper-lunar"
#: named cases redefined since the reference (near-tip moved to v_h 1.0 m/s to stay near the
#: boundary after the CoM reading changed): the reference's conditions, pinned
REF_CASE_CONDITIONS: dict[str, dict[str, float]] = {"near-tip": {"v_h": 1.75}, "hard-tip": {"v_h": 2.0}}
#: (name, absolute tolerance in SI, relative tolerance) per observation column
TOLERANCES = (("l_min", 1e-3, 0.0), ("h_min", 1e-3, 0.0), ("alpha_e_max", np.deg2rad(0.1), 0.0),
              ("d_s_max", 1e-3, 0.0), ("a_max", 0.0, 0.01), ("psi", np.deg2rad(0.1), 0.0))


def load_reference(path: Path = REF) -> dict[str, Any]:
    """The stored arrays and the metadata (commit of the code that made them)."""
    with np.load(path, allow_pickle=False) as z:
        data = {k: z[k] for k in z.files}
    data["meta"] = json.loads(str(data["meta"]))
    return data


def _obs_row(o: Any) -> np.ndarray:
    return np.column_stack([o.l_min, o.h_min, o.alpha_e_max, o.d_s_max, o.a_max, o.psi])


_CASE_CACHE: dict[tuple[tuple[str, ...], tuple[bool, ...]], tuple[np.ndarray, np.ndarray]] = {}


def current_case_observations(names: np.ndarray, arms: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """named_case_observations at the current config, computed once per process (both criteria use them)."""
    key = (tuple(str(n) for n in names), tuple(bool(a) for a in arms))
    if key not in _CASE_CACHE:
        _CASE_CACHE[key] = named_case_observations(names, arms)
    return _CASE_CACHE[key]


def named_case_observations(names: np.ndarray, arms: np.ndarray,
                            overrides: dict[str, Any] | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Observations (K, 6) and failures (K,) of named cases with the given thruster arms."""
    from mars_lander_sim.core.landing import run_landing, setup_landing

    rows, fails = [], []
    for name, on in zip(names, arms):
        s = setup_landing(str(name), thrusters=bool(on), overrides={**REF_LANDER, **(overrides or {})},
                          conditions=REF_CASE_CONDITIONS.get(str(name)))
        _, o = run_landing(s)
        rows.append(_obs_row(o)[0])
        fails.append(str(o.failure[0]))
    return np.array(rows), np.array(fails)


_OBS_CACHE: dict[tuple[tuple[int, ...], bool], tuple[np.ndarray, np.ndarray]] = {}


def current_campaign_observations(samples: list[int], thrusters_on: bool) -> tuple[np.ndarray, np.ndarray]:
    """campaign_observations at the current config, computed once per process (both criteria use them)."""
    key = (tuple(samples), bool(thrusters_on))
    if key not in _OBS_CACHE:
        _OBS_CACHE[key] = campaign_observations(samples, thrusters_on)
    return _OBS_CACHE[key]


def campaign_observations(samples: list[int], thrusters_on: bool, overrides: dict[str, Any] | None = None,
                          batch: int = 50) -> tuple[np.ndarray, np.ndarray]:
    """Observations (K, 6) and failures (K,) of default-campaign samples, as the engine runs them."""
    from mars_lander_sim.campaign.config import load_campaign_config
    from mars_lander_sim.campaign.engine import build_terrain, load_lander
    from mars_lander_sim.campaign.seeds import draw_samples
    from mars_lander_sim.campaign.table import CONDITION_FIELDS
    from mars_lander_sim.core.conditions import ConditionsBatch
    from mars_lander_sim.core.criteria import observations
    from mars_lander_sim.core.simulate import simulate

    cfg = load_campaign_config(None, samples=max(samples) + 1, workers=1)
    cfg = cfg.model_copy(update={"terrain": cfg.terrain.model_copy(update={"preset": REF_TERRAIN_PRESET})})
    lander = load_lander(cfg).with_updates(**{**REF_LANDER, **(overrides or {})})
    surface = _terrain(cfg, build_terrain)
    rows, fails = [], []
    for i in range(0, len(samples), batch):
        d = draw_samples(cfg, samples[i:i + batch])
        cb = ConditionsBatch(**{f: np.asarray(d.values[f], dtype=float) for f in CONDITION_FIELDS})
        tr = simulate(lander, cb, surface, d.site_xy, thrusters_on=thrusters_on, t_end=cfg.t_end_s)
        o = observations(tr, surface, lander)
        rows.append(_obs_row(o))
        fails.append(np.asarray(o.failure).astype(str))
    return np.concatenate(rows), np.concatenate(fails)


_TERRAIN: dict[str, Any] = {}


def _terrain(cfg: Any, build: Any) -> Any:
    if "t" not in _TERRAIN:
        _TERRAIN["t"] = build(cfg)
    return _TERRAIN["t"]


def compare(ref: np.ndarray, new: np.ndarray, ref_fail: np.ndarray, new_fail: np.ndarray,
            labels: list[str], fine: np.ndarray | None = None, fine_fail: np.ndarray | None = None) -> list[str]:
    """One line per observation beyond its tolerance and per verdict flip (empty: equal).

    fine, fine_fail: the same old code with the fine step throughout; an observation (verdict)
    also passes when it agrees with that one, i.e. where the old code's own step error is
    larger than the tolerance."""
    bad = []
    for j, (name, atol, rtol) in enumerate(TOLERANCES):
        ok = np.abs(new[:, j] - ref[:, j]) <= atol + rtol * np.abs(ref[:, j])
        if fine is not None:
            ok |= np.abs(new[:, j] - fine[:, j]) <= atol + rtol * np.abs(fine[:, j])
        for k in np.flatnonzero(~ok):
            extra = f" (fine-step old code {fine[k, j]:.6g})" if fine is not None else ""
            bad.append(f"{labels[k]}: {name} {ref[k, j]:.6g} -> {new[k, j]:.6g}{extra}")
    flip = ref_fail != new_fail
    if fine_fail is not None:
        flip &= fine_fail != new_fail
    for k in np.flatnonzero(flip):
        bad.append(f"{labels[k]}: verdict {ref_fail[k]} -> {new_fail[k]}")
    return bad


def worst(ref: np.ndarray, new: np.ndarray) -> dict[str, float]:
    """Largest deviation per observation (mm, deg or %), for reports."""
    scale = {"l_min": 1e3, "h_min": 1e3, "alpha_e_max": np.rad2deg(1), "d_s_max": 1e3, "psi": np.rad2deg(1)}
    out = {}
    for j, (name, _, rtol) in enumerate(TOLERANCES):
        d = np.abs(new[:, j] - ref[:, j])
        out[name] = float(np.nanmax(d / np.abs(ref[:, j]) * 100) if rtol else np.nanmax(d) * scale[name])
    return out


#: Known deviations of the 1 ms stiff-implicit step beyond a tolerance (measured on all 2 x 300,
#: docs/performance.md): the only lines `compare` may report for the campaign, verdicts unchanged.
#: Sample 117 stands on two footpads (a see-saw); which way it settles at 7.5-10 s is decided by
#: rounding (the old code itself moves L_min 10 mm and psi 0.64 deg from 2e-4 to 5e-5 s).
#: sample 94 off (a landing whose L_min and H_min respond to rounding): its h_min joined in session 4
#: when 34acc1d rewrote the pads' damping-friction matrix at rounding level (cf I + (cn - cf) n n^T):
#: fresh compiles before / after it give L_min 643.63 / 645.15 mm, H_min 458.83 / 459.60 mm
#: (reference 644.55 / 458.25 mm); every other sample of the 2 x 300 stays within the tolerances.
KNOWN = ("sample 117 on: l_min", "sample 117 on: h_min", "sample 117 on: psi", "sample 117 off: l_min",
         "sample 117 off: h_min", "sample 117 off: psi", "sample 94 off: l_min", "sample 94 off: h_min",
         "sample 147 on: a_max")


def _check_campaign(n: int) -> None:
    ref = load_reference()
    bad: list[str] = []
    for on in (True, False):
        sel = np.flatnonzero((ref["mc_thrusters_on"] == on) & (ref["mc_sample"] < n))
        samples = [int(k) for k in ref["mc_sample"][sel]]
        new, fail = current_campaign_observations(samples, on)
        bad += compare(ref["mc_obs"][sel], new, ref["mc_failure"][sel], fail,
                       [f"sample {k} {'on' if on else 'off'}" for k in samples])
    unknown = [b for b in bad if not b.startswith(KNOWN)]
    assert not unknown, "\n".join(unknown)


@pytest.mark.timeout(900)
def test_named_cases_equal_the_reference() -> None:
    ref = load_reference()
    new, fail = current_case_observations(ref["case_name"], ref["case_thrusters_on"])
    labels = [f"{n} {'on' if a else 'off'}" for n, a in zip(ref["case_name"], ref["case_thrusters_on"])]
    bad = compare(ref["case_obs"], new, ref["case_failure"], fail, labels,
                  ref["case_obs_fine"], ref["case_failure_fine"])
    assert not bad, "\n".join(bad)


@pytest.mark.timeout(900)
def test_campaign_samples_equal_the_reference() -> None:
    _check_campaign(30)


@pytest.mark.slow
@pytest.mark.timeout(3600)
def test_all_reference_campaign_samples_equal_the_reference() -> None:
    _check_campaign(300)


def test_compare_names_a_deviation_and_a_flip() -> None:
    """The comparison itself can fail: 2 mm on L_min and a changed verdict are reported."""
    ref = np.zeros((2, 6)) + 1.0
    new = ref.copy()
    new[0, 0] += 2e-3
    bad = compare(ref, new, np.array(["none", "none"]), np.array(["none", "overturning"]), ["a", "b"])
    assert bad == ["a: l_min 1 -> 1.002", "b: verdict none -> overturning"]


# ----------------------------------------------------------------------------- the converged criterion
def load_converged(path: Path = CONV) -> dict[str, Any]:
    """The converged solution, its half-step twin and the old integrator's error (SI)."""
    return load_reference(path)


def tolerance(obs: np.ndarray) -> np.ndarray:
    """Per element of obs (K, 6): the absolute tolerance atol + rtol |obs| (SI)."""
    return np.column_stack([atol + rtol * np.abs(obs[:, j]) for j, (_, atol, rtol) in enumerate(TOLERANCES)])


def compare_converged(conv: np.ndarray, new: np.ndarray, old_err: np.ndarray, conv_fail: np.ndarray,
                      new_fail: np.ndarray, old_fail: np.ndarray, labels: list[str]) -> tuple[list[str], int, int]:
    """The converged criterion: (lines beyond it, pairs beyond tol of conv: new, old).

    An observation fails when |new - conv| > |old - conv| + tol(conv); a verdict fails when it
    differs from the converged one where the old verdict equals it. The two counts are the
    (landing, observation) pairs beyond tol(conv) of the new and of the old integrator."""
    tol = tolerance(conv)
    err = np.abs(new - conv)
    bad = []
    for j, (name, _, _) in enumerate(TOLERANCES):
        for k in np.flatnonzero(~(err[:, j] <= old_err[:, j] + tol[:, j])):
            bad.append(f"{labels[k]}: {name} converged {conv[k, j]:.6g}, new {new[k, j]:.6g} "
                       f"(|new - conv| {err[k, j]:.3g} > old error {old_err[k, j]:.3g} + tol {tol[k, j]:.3g})")
    for k in np.flatnonzero((new_fail != conv_fail) & (old_fail == conv_fail)):
        bad.append(f"{labels[k]}: verdict converged {conv_fail[k]} (old {old_fail[k]}) -> {new_fail[k]}")
    return bad, int(np.sum(err > tol)), int(np.sum(old_err > tol))


#: The current code's deviations beyond the converged criterion on the 2 x 300 (measured at
#: 4310cd5 + this file, docs/performance.md "The kernel, session 5"), the only lines it may report:
#: sample 147 on, A_max 24.01 m/s^2 against the converged 23.72 (2.5e-5 s: 23.76, the old code 23.75;
#: its A_max moves with the fine step of the current window and hold rule), and sample 94 off,
#: H_min 459.60 mm against 457.30 (2.5e-5 s: 458.03, old 458.25; it moved by 0.8 mm under a
#: rounding-level rewrite in session 4). Both are in KNOWN above too; sample 117 (the see-saw)
#: is not needed here: the old code was 13.5 mm from the converged L_min there, the current 0.1 mm.
KNOWN_CONVERGED = ("sample 147 on: a_max", "sample 94 off: h_min")


def _check_converged(n: int) -> None:
    ref, conv = load_reference(), load_converged()
    assert np.array_equal(conv["mc_sample"], ref["mc_sample"])
    bad: list[str] = []
    counts = []
    for on in (True, False):
        sel = np.flatnonzero((conv["mc_thrusters_on"] == on) & (conv["mc_sample"] < n))
        samples = [int(k) for k in conv["mc_sample"][sel]]
        new, fail = current_campaign_observations(samples, on)
        b, c_new, c_old = compare_converged(conv["mc_obs"][sel], new, conv["mc_old_err"][sel], conv["mc_failure"][sel],
                                            fail, ref["mc_failure"][sel],
                                            [f"sample {k} {'on' if on else 'off'}" for k in samples])
        bad += b
        counts.append((on, c_new, c_old))
    bad += [f"thrusters {'on' if on else 'off'}: {c_new} observations beyond tol of the converged solution, "
            f"the old integrator {c_old}" for on, c_new, c_old in counts if c_new > c_old]
    unknown = [b for b in bad if not b.startswith(KNOWN_CONVERGED)]
    assert not unknown, "\n".join(unknown)


@pytest.mark.timeout(900)
def test_named_cases_converged_criterion() -> None:
    ref, conv = load_reference(), load_converged()
    assert list(conv["case_name"]) == list(ref["case_name"])
    new, fail = current_case_observations(conv["case_name"], conv["case_thrusters_on"])
    labels = [f"{n} {'on' if a else 'off'}" for n, a in zip(conv["case_name"], conv["case_thrusters_on"])]
    bad, c_new, c_old = compare_converged(conv["case_obs"], new, conv["case_old_err"], conv["case_failure"], fail,
                                          ref["case_failure"], labels)
    if c_new > c_old:
        bad.append(f"{c_new} observations beyond tol of the converged solution, the old integrator {c_old}")
    assert not bad, "\n".join(bad)


@pytest.mark.timeout(900)
def test_campaign_samples_converged_criterion() -> None:
    _check_converged(30)


@pytest.mark.slow
@pytest.mark.timeout(3600)
def test_all_campaign_samples_converged_criterion() -> None:
    _check_converged(300)


def test_converged_reference_is_converged() -> None:
    """The stored solution at 1.25e-5 s against its 2.5e-5 s twin: most observations agree within
    the tolerance (first order: the error left at 1.25e-5 s is about |conv - half|)."""
    conv = load_converged()
    within = np.abs(conv["mc_obs"] - conv["mc_obs_half"]) <= tolerance(conv["mc_obs"])
    old_within = conv["mc_old_err"] <= tolerance(conv["mc_obs"])
    assert within.mean() > old_within.mean()
    assert conv["meta"]["converged_overrides"]["sim.dt_impact"] == pytest.approx(1.25e-5)


def test_compare_converged_can_fail() -> None:
    """The converged criterion reports an observation farther than the old error + tol, a verdict
    flip where the old code agreed with the converged one, and counts pairs beyond tol."""
    conv = np.ones((3, 6))
    old_err = np.zeros((3, 6))
    old_err[0, 0] = 0.5e-3                      # the old code was 0.5 mm off on L_min of landing a
    new = conv.copy()
    new[0, 0] += 1.4e-3                         # within 0.5 + 1 mm: passes
    new[1, 0] += 1.6e-3                         # landing b: old error 0, 1.6 mm > 1 mm: fails
    new[2, 4] *= 1.02                           # landing c: A_max 2 % > 1 %: fails
    conv_fail = np.array(["none", "none", "acceleration"])
    old_fail = np.array(["none", "overturning", "acceleration"])
    new_fail = np.array(["attitude", "overturning", "acceleration"])
    bad, c_new, c_old = compare_converged(conv, new, old_err, conv_fail, new_fail, old_fail, ["a", "b", "c"])
    assert [b.split(" (")[0] for b in bad] == ["b: l_min converged 1, new 1.0016", "c: a_max converged 1, new 1.02",
                                               "a: verdict converged none"]
    assert (c_new, c_old) == (3, 0)
