"""The pad-normal scan (mars_lander_sim/diagnose/padnormal.py, issue 16, session 18): the templates' sign
pattern per pad, the elements' hooks, the scan on synthetic templates, the calibrated margin in config."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from mars_lander_sim.common.errors import ConfigError
from mars_lander_sim.core.extensions.plugins import SimContext
from mars_lander_sim.diagnose import padnormal as pn
from mars_lander_sim.diagnose.detect import SignalSeries


@pytest.mark.parametrize("leg, m", [(1, (0.0, -1.0)), (2, (1.0, 0.0)), (3, (0.0, 1.0)), (4, (-1.0, 0.0))])
def test_moment_signature_names_the_pad(leg: int, m: tuple[float, float]) -> None:
    """An upward force at pad p pitches / rolls the body by (r_p - r_CoM) x n (Eq. 7-8): a distinct sign per pad."""
    assert np.allclose(pn.moment_signature(leg), m)


def test_elements_act_at_one_pad_along_the_normal_only_while_it_presses() -> None:
    n = np.array([0.0, 0.1, 1.0]) / np.linalg.norm([0.0, 0.1, 1.0])
    ctx = SimContext(g=3.71, mass=600.0, normal=n, n_samples=7)
    rows = np.array([[0.1, k, 500.0] for k in range(1, 8)])
    term = pn.PadNormalElements(rows, ctx)
    pad = np.tile((200.0 * n)[None, None, :], (7, 4, 1))
    pad[1, 1] = 10.0 * n  # pad 2 of row 2 barely touches: no element force there
    s = {"pad_force": pad}
    F = term.pad_force(0.11, s)
    assert np.allclose(F[0, 0], 500.0 * n) and np.allclose(F[0, 1:], 0.0)
    assert np.allclose(F[1], 0.0)
    assert np.allclose(F[2, 2], 500.0 * n) and np.allclose(F[3, 3], 500.0 * n)
    assert np.allclose(F[4:], 0.0)
    Fb, Mb = term.body_wrench(0.11, s)
    assert np.allclose(Fb[4], 500.0 * n) and np.allclose(Fb[[0, 1, 2, 3, 5, 6]], 0.0)
    assert np.allclose(Mb[5], [500.0, 0.0, 0.0]) and np.allclose(Mb[6], [0.0, 500.0, 0.0])
    assert np.allclose(term.pad_force(0.125, s), 0.0) and np.allclose(term.body_wrench(0.09, s)[0], 0.0)


def _synthetic_tm(rng: np.random.Generator) -> dict:
    """Templates on a toy pose channel (roll, pitch, z): a pad's element tilts the body along its moment
    signature and lifts it; the CoM's only lifts; the moment's only tilts."""
    t = np.arange(0.0, 0.6, 0.002)
    refs = 0.02 + pn.ELEM_S * np.arange(len(pn.REF_S))
    H = {}

    def resp(t0: float) -> np.ndarray:
        return np.clip(t - t0, 0.0, None) * np.exp(-np.clip(t - t0, 0.0, None) / 0.05)

    for j, r0 in enumerate(refs):
        g = resp(r0)[:, None]
        for p in (1, 2, 3, 4):
            mx, my = pn.moment_signature(p)
            H[(f"pad{p}", 0, j)] = {"pose": g * np.array([mx, my, 0.4])}
        H[("com", 0, j)] = {"pose": g * np.array([0.0, 0.0, 0.4])}
        H[("moment", 0, j)] = {"pose": g * np.array([1.0, 0.0, 0.0])}
        H[("moment", 1, j)] = {"pose": g * np.array([0.0, 1.0, 0.0])}
    return {"H": H, "refs": refs, "times": {"pose": t}, "names": {"pose": ("roll", "pitch", "z")}, "t_touch": 0.0}


def _with_residual(tm: dict, r: np.ndarray, sd: float) -> dict:
    t = tm["times"]["pose"]
    tm["series"] = [SignalSeries("pose", s, t, r[:, j], np.full(t.size, sd ** 2), np.zeros((t.size, 1)))
                    for j, s in enumerate(tm["names"]["pose"])]
    return tm


@pytest.mark.parametrize("leg", [1, 2, 3, 4])
def test_scan_takes_the_pad_whose_profile_is_in_the_residual(leg: int) -> None:
    rng = np.random.default_rng(leg)
    tm = _synthetic_tm(rng)
    j = 5  # a box of 3 elements from the 6th reference
    r = sum(800.0 * tm["H"][(f"pad{leg}", 0, j + k)]["pose"] for k in range(3))
    sd = 0.03 * float(np.abs(r).max())
    tm = _with_residual(tm, r + rng.normal(0.0, sd, r.shape), sd)
    ev = pn.evidence(tm, margin=10.0)
    assert ev["leg"] == leg and ev["significant"]
    prof = ev["profiles"][f"pad{leg}"]
    assert abs(prof["t0"] - tm["refs"][j]) <= 0.0045 and prof["amp"][0] == pytest.approx(800.0, rel=0.1)


def test_a_com_force_or_a_pure_moment_is_not_a_pad() -> None:
    rng = np.random.default_rng(7)
    for model, amp in (("com", 900.0), ("moment", 900.0)):
        tm = _synthetic_tm(rng)
        r = sum(amp * tm["H"][(model, 0, 4 + k)]["pose"] for k in range(4))
        if model == "moment":  # a moment between pads 1 and 2's directions: no preferred pad
            r = r + sum(amp * tm["H"][(model, 1, 4 + k)]["pose"] for k in range(4))
        sd = 0.03 * float(np.abs(r).max())
        tm = _with_residual(tm, r + rng.normal(0.0, sd, r.shape), sd)
        ev = pn.evidence(tm, margin=10.0)
        part = {"com": "com", "moment": "moment_axis"}[model]
        spread = 2.0 * pn.SPREAD_Z * np.sqrt(max(ev["q1"].values()))
        assert ev["margins"][part] < spread and not ev["significant"], (model, ev["q1"], ev["margins"])


def test_the_calibrated_margin_is_in_config() -> None:
    null = pn.load_null()
    assert np.isfinite(null.margin_q1) and null.margin_q1 > null.calibration["largest"]
    assert null.calibration["n_clean"] >= 10 and 0.0 < null.calibration["target_per_recording"] <= 0.05
    assert "leave_one_out_false_alarms" in null.calibration


def test_load_null_names_the_bad_field(tmp_path: Path) -> None:
    p = tmp_path / "null.yaml"
    p.write_text("calibration: {}\n")
    with pytest.raises(ConfigError, match="margin_q1"):
        pn.load_null(p)
    with pytest.raises(ConfigError, match="pad-normal margin .*not found"):
        pn.load_null(tmp_path / "absent.yaml")


def test_dev_effects_act_at_one_pad_along_the_normal_with_their_sign() -> None:
    """test/outside_dev_effects18p.py: each variant's force is along n at its own pad only, while it presses."""
    import outside_dev_effects18p as e

    n = np.array([0.0, 0.0, 1.0])
    for cls, sign in ((e.PadRockCrush, -1.0), (e.PadBuriedStone, 1.0), (e.PadSoftPocket, -1.0)):
        th = cls.draw(np.random.default_rng(5))[None, :].repeat(2, axis=0)
        th[:, 3] = [2.0, 4.0]
        term = cls(th, SimContext(g=3.71, mass=600.0, normal=n, n_samples=2))
        press = {"pad_force": np.tile((300.0 * n)[None, None, :], (2, 4, 1))}
        term.pad_force(0.0, press)  # first contact of every pad at t = 0
        tmid = th[0, 1] + 0.5 * th[0, 2]
        F = term.pad_force(tmid, press)
        assert np.sign(F[0, 1, 2]) == sign and np.sign(F[1, 3, 2]) == sign
        assert np.allclose(F[0, [0, 2, 3]], 0.0) and np.allclose(F[1, :3], 0.0) and np.allclose(F[..., :2], 0.0)
        lifted = {"pad_force": np.zeros((2, 4, 3))}
        assert np.allclose(term.pad_force(tmid, lifted), 0.0)


@pytest.mark.slow
@pytest.mark.timeout(1800)
def test_a_buried_stone_under_pad_3_is_unexplained_with_pad_3_first(tmp_path: Path) -> None:
    """One whole diagnosis of development seed 272 rec_002 (a 727 N, 31 ms push at pad 3, 32 ms after that pad's
    contact; `mars-lander corpus --n 3 --seed 272` with this session's effects): measured before this
    module `unexplained` with legs [] and the onset -6 ms from the truth's 5 % point; with it pad 3 first
    (score 254.6 against the calibrated threshold), the onset unchanged, the verdict unchanged."""
    import yaml

    import outside_dev_effects18p as e
    from mars_lander_sim.diagnose.corpus import generate
    from mars_lander_sim.diagnose.fitting import Diagnoser

    generate(3, 272, tmp_path, effects=[e.PadRockCrush, e.PadBuriedStone, e.PadSoftPocket])
    key = yaml.safe_load((tmp_path / "key.yaml").read_text())["recordings"][2]
    assert key["effect"] == "pad_buried_stone" and key["leg"] == 3
    d = Diagnoser()
    d.fit(tmp_path / key["bag"])
    v = d.to_dict()
    assert v["verdict"] == "unexplained"
    assert v["pad_normal"]["taken"] and v["legs"][0] == 3 and "pad 3: ground-normal force profile" in v["reason"]
    assert v["onset_s"] == v["pad_normal"]["onset_located_s"]
    assert abs(v["onset_s"] - key["onset_recording_s"]) <= 0.010
