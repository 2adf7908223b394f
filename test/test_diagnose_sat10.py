"""Fast tests of session 10's non-linear sensor laws (sensorlaws.py) and of their proposal
(lawpropose.propose_sensor_law) on toy residual vectors made by the real sensor hooks (issue 16;
docs/diagnose.md "Session 10: sensor-law proposals")."""
from __future__ import annotations

from types import SimpleNamespace
from typing import Any

import numpy as np
import pytest

from mars_lander_sim.diagnose.profiles import STROKE_SIGNALS
from mars_lander_sim.diagnose.sensorlaws import (
    AccelAsymLaw, AccelClipLaw, AccelCubicLaw, AccelDeadbandLaw, StrokeClipLaw,
)

CTX = SimpleNamespace(n_samples=1)
T = 700
DT = 1e-3
T_TOUCH = 0.01   # recording (= sim) time of touchdown; the residual starts at 0 (10 ms before it)
SIG_F = 0.3      # accelerometer noise, m/s^2
SIG_D = 5e-5     # stroke noise, m
TT: np.ndarray = np.asarray(np.arange(T) * DT, dtype=np.float64)


def _model_f() -> np.ndarray:
    """(T, 3) body specific force (m/s^2): 0 in free fall, an impact peak of ~75 m/s^2 on z with a
    second smaller one, then standing at 3.71; small x and y of both signs."""
    ta = TT - T_TOUCH
    fz = np.where(ta > 0, 3.71 * (1 - np.exp(-ta / 0.05)) + 72 * np.exp(-((ta - 0.03) / 0.012) ** 2)
                  + 25 * np.exp(-((ta - 0.09) / 0.015) ** 2), 0.0)
    fx = np.where(ta > 0, 6 * np.sin(2 * np.pi * 7 * ta) * np.exp(-ta / 0.15), 0.0)
    fy = np.where(ta > 0, -4 * np.sin(2 * np.pi * 5 * ta) * np.exp(-ta / 0.2), 0.0)
    return np.column_stack([fx, fy, fz])


def _model_strokes() -> np.ndarray:
    """(T, 8) crush-like stroke histories (m), 4-25 mm, different per strut."""
    ta = TT - T_TOUCH
    return np.column_stack([np.where(ta > 0, (0.004 + 0.003 * j) * (1 - np.exp(-ta / (0.008 + 0.004 * j))), 0.0)
                            for j in range(8)])


def _diag(f_read: np.ndarray, D_read: np.ndarray, flagged: list[str], pose_excess: float = 0.0, seed: int = 0) -> Any:
    """A fake Diagnoser whose residuals come from the real sensor hooks: model f and D, the
    recording f_read (T, 3) + noise SIG_F and D_read (T, 8) + noise SIG_D, and a pose channel of
    white noise (plus ``pose_excess`` noise units of a slow wave: a channel that mismatches by
    itself). z = (recording - the term's reading of the model) / noise (zvector order)."""
    rng = np.random.default_rng(seed)
    F, D = _model_f(), _model_strokes()
    recf = f_read + SIG_F * rng.normal(size=F.shape)
    recd = D_read + SIG_D * rng.normal(size=D.shape)
    pose = rng.normal(size=(T, 6)) + pose_excess * np.sin(2 * np.pi * 3 * TT)[:, None]
    chans = {"accel": ("f_x", "f_y", "f_z"), "pose": tuple(f"p{i}" for i in range(6)), "strokes": STROKE_SIGNALS}
    labels = [(c, sg) for c in sorted(chans) for _ in range(T) for sg in chans[c]]

    def zof(term: Any) -> np.ndarray:
        f = F if term is None else term.sensor("accel", TT, {"f": F}, 0, T_TOUCH)["f"]
        s = D if term is None else term.sensor("strokes", TT, {"stroke": D}, 0, T_TOUCH)["stroke"]
        return np.concatenate([((recf - f) / SIG_F).ravel(), pose.ravel(), ((recd - s) / SIG_D).ravel()])

    d = SimpleNamespace(library_={})
    d._batch_z = lambda rows: [zof(d.library_[nm](np.asarray(th, dtype=float)[None, :], CTX)) for nm, th in rows]
    prof = SimpleNamespace(channels={c: SimpleNamespace(signals=sg) for c, sg in chans.items()})
    d.recording_ = SimpleNamespace(channels={c: SimpleNamespace(t=TT) for c in chans}, profile=prof)
    d.mismatches_ = [SimpleNamespace(channel=f.split("/")[0], signal=f.split("/")[1]) for f in flagged]
    sig = {"accel": np.full(3, SIG_F), "pose": np.ones(6), "strokes": np.full(8, SIG_D)}
    d.__dict__.update(_zsignals=lambda: labels, _z_nominal=zof(None), residuals_before_={c: None for c in chans},
                      sigma_model_={}, nominal_pred_={"accel": (TT, F), "strokes": (TT, D)},
                      alignment_=SimpleNamespace(t_touch_rec=T_TOUCH, offset=0.0, sigma=sig),
                      _zbasis=lambda: np.zeros((len(labels), 0)))
    return d


def _theta(*x: float) -> np.ndarray:
    return np.array([x], dtype=float)


def test_laws_act_on_their_axis_or_strut_and_null_means_no_effect() -> None:
    """Each law changes its own axis (or strut) only, as its formula says; at its parameter's null
    value it returns the reading unchanged (the dict itself)."""
    F, D = _model_f(), _model_strokes()
    raw = {"f": F}
    for cls, p, want in ((AccelClipLaw, 40.0, np.clip(F[:, 2], -40, 40)),
                         (AccelDeadbandLaw, 2.0, np.sign(F[:, 2]) * np.maximum(np.abs(F[:, 2]) - 2.0, 0.0)),
                         (AccelCubicLaw, -0.1, F[:, 2] - 0.1 * F[:, 2] ** 3 / 2500.0),
                         (AccelAsymLaw, 0.2, F[:, 2] + 0.2 * np.minimum(F[:, 2], 0.0))):
        g = cls(_theta(p, 2), CTX).sensor("accel", TT, raw, 0, T_TOUCH)["f"]  # type: ignore[arg-type]
        assert np.allclose(g[:, 2], want) and np.allclose(g[:, :2], F[:, :2])
        assert cls(_theta(cls.params[0].null, 2), CTX).sensor("accel", TT, raw, 0, T_TOUCH) is raw  # type: ignore[arg-type]
        assert cls(_theta(p, 2), CTX).sensor("strokes", TT, {"stroke": D}, 0, T_TOUCH)["stroke"] is D  # type: ignore[arg-type]
    s = StrokeClipLaw(_theta(0.01, 6), CTX).sensor("strokes", TT, {"stroke": D}, 0, T_TOUCH)["stroke"]  # type: ignore[arg-type]
    assert np.allclose(s[:, 5], np.minimum(D[:, 5], 0.01)) and np.allclose(np.delete(s, 5, axis=1), np.delete(D, 5, axis=1))
    rawd = {"stroke": D}
    assert StrokeClipLaw(_theta(StrokeClipLaw.params[0].null, 6), CTX).sensor("strokes", TT, rawd, 0, T_TOUCH) is rawd  # type: ignore[arg-type]


def _propose(f_read: np.ndarray, D_read: np.ndarray, flagged: list[str], **kw: Any) -> dict[str, Any]:
    from mars_lander_sim.diagnose.lawpropose import propose_sensor_law

    return propose_sensor_law(_diag(f_read, D_read, flagged, **kw))


@pytest.mark.parametrize("kind, law, value, tol", [
    ("clip", lambda f: np.clip(f, -45.0, 45.0), 45.0, 1.0),
    ("deadband", lambda f: np.sign(f) * np.maximum(np.abs(f) - 2.5, 0.0), 2.5, 0.25),
    ("cubic", lambda f: f - 0.1 * f ** 3 / 2500.0, -0.1, 0.01),
])
def test_accelerometer_law_is_proposed_with_its_kind_and_value(kind: str, law: Any, value: float, tol: float) -> None:
    """f_z read through a saturation at 45 m/s^2, a 2.5 m/s^2 dead band or a cubic gain k3 = -0.1:
    proposed as that law of f_z with its value, out of sample >= 0.9 and above the linear scale's."""
    f = _model_f()
    f[:, 2] = law(f[:, 2])
    out = _propose(f, _model_strokes(), ["accel/f_z"])
    assert out["status"] == "proposed", out["status"]
    term = out["terms"][0]
    assert (term["law"], term["signal"]) == (kind, "f_z")
    assert term["value"] == pytest.approx(value, abs=tol)
    assert out["share_out_of_sample"] >= 0.9 and out["share_out_of_sample"] > out["share_linear_scale"] + 0.1


def test_linear_scale_and_noise_are_not_proposed_as_a_law() -> None:
    """f_z read 12 % low (a linear scale factor) is no non-linear law: nothing proposed (the linear
    scale explains as much); nor is a recording that is noise only."""
    f = _model_f()
    f[:, 2] *= 0.88
    out = _propose(f, _model_strokes(), ["accel/f_z"])
    assert out["status"].startswith("nothing sensible found") and "linear scale" in out["status"]
    out = _propose(_model_f(), _model_strokes(), ["accel/f_z"])
    assert out["status"] != "proposed" and not out["terms"]


def test_saturation_not_proposed_when_another_channel_mismatches_by_itself() -> None:
    """Rule 1: the same f_z saturation, but the pose mismatches by itself (a slow wave of 3 noise
    units on every pose signal): a law of the accelerometer cannot move the pose, nothing proposed."""
    f = _model_f()
    f[:, 2] = np.clip(f[:, 2], -45.0, 45.0)
    out = _propose(f, _model_strokes(), ["accel/f_z", "pose/p0"], pose_excess=3.0)
    assert out["status"].startswith("nothing sensible found") and "pose" in out["status"] and not out["terms"]


def test_stroke_saturation_is_proposed_on_its_strut() -> None:
    """Strut 5 (leg 3's first) saturates at 60 % of its peak: proposed as that strut's clip, c within
    2 % of the truth."""
    D = _model_strokes()
    c = 0.6 * float(D[:, 4].max())
    D[:, 4] = np.minimum(D[:, 4], c)
    out = _propose(_model_f(), D, ["strokes/stroke_3_1"])
    assert out["status"] == "proposed", out["status"]
    term = out["terms"][0]
    assert (term["law"], term["signal"]) == ("stroke_clip", "stroke_3_1")
    assert term["value"] == pytest.approx(c, rel=0.02)


def test_law_z_sees_a_clip_beside_a_fitted_scale_and_not_a_right_scale() -> None:
    """Check 7's second statistic (levelsplit.law_z) on arrays: f_z read 10 % high (a right scale,
    fitted) leaves noise, and the clip columns added to the scale stay under LAW_Z; f_z clipped at
    45 m/s^2 with the scale fitted over it gives a clip weight far above LAW_Z (one-sided)."""
    from mars_lander_sim.diagnose.levelsplit import LAW_Z, law_z

    rng = np.random.default_rng(3)
    f = _model_f()[:, 2]
    levels = np.linspace(0.3, 0.99, 24) * f.max()
    R = np.column_stack([(np.clip(f, -c, c) - f) / SIG_F for c in levels])   # the clip's response columns
    J = (f / SIG_F)[:, None]                                                 # the scale's, per unit s
    blocks = np.floor(TT / 0.05)
    for read, big in ((1.1 * f, False), (np.clip(f, -45.0, 45.0), True)):
        y = (read + SIG_F * rng.normal(size=f.size) - f) / SIG_F
        s = float(J[:, 0] @ y) / float(J[:, 0] @ J[:, 0])
        z = y - J[:, 0] * s                                                   # the residual at the fitted scale
        zq, q, step = law_z(J, -z, R, blocks, None, one_sided=True)
        assert (zq > 4 * LAW_Z) if big else (zq < LAW_Z), (zq, q, step)
