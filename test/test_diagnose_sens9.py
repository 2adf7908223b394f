"""Fast tests of session 9's stroke-transducer sensor bases (sensors.StrokeScale, StrokeDelay,
StrokeStep) and of the stroke sensor-side proposal (propose.propose_stroke_sensor) on toy residual
vectors (issue 16; docs/diagnose.md "Session 9: sensor-side proposals for the strokes")."""
from __future__ import annotations

from types import SimpleNamespace
from typing import Any

import numpy as np
import pytest

from mars_lander_sim.diagnose.profiles import STROKE_SIGNALS
from mars_lander_sim.diagnose.sensors import StrokeDelay, StrokeScale, StrokeStep

CTX = SimpleNamespace(n_samples=1)


def _theta(n: int, **at: float) -> np.ndarray:
    th = np.zeros((1, n))
    for k, v in at.items():
        th[0, int(k[1:])] = v
    return th


def test_stroke_scale_delay_step_act_on_their_strut_only() -> None:
    """StrokeScale reads (1 + s) D on strut j alone; StrokeDelay D(t - tau) (on a ramp: D - tau slope);
    StrokeStep D + b from t_touch + t_s on; none touches the accelerometer."""
    t = np.arange(0.0, 0.2, 1e-3)
    D = np.outer(0.05 * t, np.arange(1, 9))  # (T, 8) m, strut j's rate 0.05 j m/s
    raw = {"stroke": D}
    g = StrokeScale(_theta(8, p5=0.1), CTX).sensor("strokes", t, raw, 0, 0.05)["stroke"]  # type: ignore[arg-type]
    assert np.allclose(g[:, 5], 1.1 * D[:, 5]) and np.allclose(np.delete(g, 5, axis=1), np.delete(D, 5, axis=1))
    y = StrokeDelay(_theta(8, p2=0.004), CTX).sensor("strokes", t, raw, 0, 0.05)["stroke"]  # type: ignore[arg-type]
    assert np.allclose(y[10:, 2], D[10:, 2] - 0.004 * 0.15) and np.allclose(np.delete(y, 2, axis=1), np.delete(D, 2, axis=1))
    th = _theta(9, p0=-0.0004, p8=0.06)
    s = StrokeStep(th, CTX).sensor("strokes", t, raw, 0, 0.05)["stroke"]  # type: ignore[arg-type]
    assert np.allclose(s[:, 0] - D[:, 0], np.where(t >= 0.11 - 1e-12, -0.0004, 0.0))
    assert np.allclose(s[:, 1:], D[:, 1:])
    acc = {"f": np.ones((len(t), 3))}
    for term in (StrokeScale(_theta(8, p5=0.1), CTX), StrokeDelay(_theta(8, p2=0.004), CTX), StrokeStep(th, CTX)):  # type: ignore[arg-type]
        assert term.sensor("accel", t, acc, 0, 0.05) is acc


T = 600
DT = 1e-3
T_TOUCH = 0.01  # recording (= sim) time of touchdown; the residual starts at 0 (10 ms before it)
SIG = 5e-5      # stroke noise, m
TT: np.ndarray = np.asarray(np.arange(T) * DT, dtype=np.float64)


def _model_strokes() -> np.ndarray:
    """(T, 8) crush-like stroke histories (m): 0 before touchdown, rising to 4-25 mm with 8-40 ms
    time constants and a small rebound, different per strut."""
    ta = TT - T_TOUCH
    cols = []
    for j in range(8):
        D_end, tc = 0.004 + 0.003 * j, 0.008 + 0.004 * j
        cols.append(np.where(ta > 0, D_end * (1 - np.exp(-ta / tc)) * (1 + 0.05 * np.sin(2 * np.pi * 6 * ta)), 0.0))
    return np.column_stack(cols)


def _diag(read: np.ndarray, flagged: list[str], accel_excess: np.ndarray | None = None, seed: int = 0) -> Any:
    """A fake Diagnoser for propose.propose_stroke_sensor whose residuals come from the real sensor
    hooks: the model's strokes ``_model_strokes()``, the recording ``read`` (T, 8) m plus noise SIG;
    z = (recording - the candidate's reading of the model) / SIG (zvector order: channels sorted,
    samples row-major); with ``accel_excess`` (T, 3) in noise units an accelerometer channel whose
    residual it is (the stroke bases leave it alone). ``flagged``: the mismatches, 'channel/signal'."""
    rng = np.random.default_rng(seed)
    D = _model_strokes()
    rec = read + SIG * rng.normal(size=read.shape)
    chans = {"strokes": STROKE_SIGNALS, **({"accel": ("f_x", "f_y", "f_z")} if accel_excess is not None else {})}
    acc = None if accel_excess is None else (accel_excess + rng.normal(size=(T, 3))).ravel()
    labels = [(c, sg) for c in sorted(chans) for _ in range(T) for sg in chans[c]]
    times = np.concatenate([np.repeat(TT, len(chans[c])) for c in sorted(chans)])

    def zof(term: Any) -> np.ndarray:
        read_model = D if term is None else term.sensor("strokes", TT, {"stroke": D}, 0, T_TOUCH)["stroke"]
        zs = ((rec - read_model) / SIG).ravel()
        return zs if acc is None else np.concatenate([acc, zs])

    d = SimpleNamespace(library_={})
    d._batch_z = lambda rows: [zof(d.library_[nm](np.asarray(th, dtype=float)[None, :], CTX)) for nm, th in rows]
    prof = SimpleNamespace(channels={c: SimpleNamespace(signals=sg) for c, sg in chans.items()})
    d.recording_ = SimpleNamespace(channels={c: SimpleNamespace(t=TT) for c in chans}, profile=prof)
    d.mismatches_ = [SimpleNamespace(channel=f.split("/")[0], signal=f.split("/")[1], rms_over_noise=1.0, peak_score=1.0,
                                     leg=int(f.split("_")[1]) if f.startswith("strokes/") else None) for f in flagged]
    d.__dict__.update(_zsignals=lambda: labels, _z_nominal=zof(None), _zblocks=lambda: np.floor(times / 0.05),
                      residuals_before_={c: None for c in chans}, sigma_model_={},
                      alignment_=SimpleNamespace(t_touch_rec=T_TOUCH, sigma={c: np.full(len(sg), SIG) for c, sg in chans.items()}),
                      _zbasis=lambda: np.zeros((len(labels), 0)))
    return d


def _top(out: dict[str, Any]) -> dict[str, Any]:
    return max(out["terms"], key=lambda t: abs(t["weight"]) * (1.0 if t["unit"] != "s" else 0.0) + (t["unit"] == "s"))


def test_stroke_gain_is_proposed_on_its_strut() -> None:
    """Strut 6 (leg 3's second) read 9 % short: proposed as that strut's gain, s within 0.005 of -0.09,
    out-of-sample share > 0.9, no other term."""
    from mars_lander_sim.diagnose.propose import propose_stroke_sensor

    read = _model_strokes()
    read[:, 5] *= 0.91
    out = propose_stroke_sensor(_diag(read, ["strokes/stroke_3_2"]))
    assert out["status"] == "proposed" and out["share_out_of_sample"] > 0.9
    assert [(t["class"], t["strut"], t["leg"]) for t in out["terms"]] == [("stroke_scale_basis", 6, 3)]
    assert out["terms"][0]["weight"] == pytest.approx(-0.09, abs=0.005)


def test_stroke_lag_is_proposed_with_its_time_constant() -> None:
    """Strut 3 read through a 4 ms first-order lag (the truth's exact filter): proposed as that strut's
    lag (the exact-lag basis at its fitted tau, sensors.StrokeLag), tau within 10 % of 4 ms and the
    response's factor a within 10 % of 1."""
    from mars_lander_sim.diagnose.propose import propose_stroke_sensor
    from mars_lander_sim.diagnose.sensors import first_order_lag

    read = _model_strokes()
    read[:, 2] = first_order_lag(TT, read[:, 2], 0.004)
    out = propose_stroke_sensor(_diag(read, ["strokes/stroke_2_1"]))
    assert out["status"] == "proposed" and out["share_out_of_sample"] > 0.9
    lag = [t for t in out["terms"] if t["class"] == "stroke_lag_basis"]
    assert len(lag) == 1 and lag[0]["strut"] == 3
    assert lag[0]["lag_tau_s"] == pytest.approx(0.004, rel=0.1)
    assert lag[0]["weight"] / lag[0]["lag_tau_s"] == pytest.approx(1.0, rel=0.1)


def test_stroke_offset_step_is_proposed_at_its_time_and_noise_is_not() -> None:
    """Strut 3's reading steps by +0.4 mm (8 noise units) 60 ms after touchdown: proposed as that
    strut's offset step within 10 ms of it (the step columns are the touchdown step's column zeroed
    before t_s: propose.stroke_columns); the same strokes without the step are not proposed."""
    from mars_lander_sim.diagnose.propose import propose_stroke_sensor

    read = _model_strokes()
    read[:, 2] += 0.0004 * (TT - T_TOUCH >= 0.06)
    out = propose_stroke_sensor(_diag(read, ["strokes/stroke_2_1"]))
    assert out["status"] == "proposed" and out["share_out_of_sample"] > 0.8, out["status"]
    big = max(out["terms"], key=lambda t: abs(t["weight"]))
    assert big["class"] == "stroke_step_basis" and big["strut"] == 3
    assert abs(big["t_s_after_touchdown"] - 0.06) <= 0.01 + 1e-9
    assert sum(t["weight"] for t in out["terms"] if t["class"] == "stroke_step_basis") == pytest.approx(0.0004, abs=0.0001)
    noise = propose_stroke_sensor(_diag(_model_strokes(), ["strokes/stroke_2_1"], seed=1))
    assert noise["status"] != "proposed"


def test_a_residual_the_stroke_bases_cannot_reach_is_not_proposed() -> None:
    """A physical change shows on the accelerometer as well as on a stroke: though the stroke part is a
    5 % gain's (most of the excess: the strokes are precise), a stroke transducer cannot move the
    accelerometer, which mismatches by itself: not proposed; the same strokes with a quiet
    accelerometer are."""
    from mars_lander_sim.diagnose.propose import propose_stroke_sensor

    read = _model_strokes()
    read[:, 2] *= 0.95
    pulse = np.column_stack([np.zeros(T), np.zeros(T), 30.0 * np.exp(-((TT - 0.05) / 0.02) ** 2)])
    out = propose_stroke_sensor(_diag(read, ["strokes/stroke_2_1", "accel/f_z"], accel_excess=pulse))
    assert out["status"].startswith("nothing sensible found") and list(out["excess_other_channels"]) == ["accel"]
    alone = propose_stroke_sensor(_diag(read, ["strokes/stroke_2_1", "accel/f_z"], accel_excess=0.0 * pulse))
    assert alone["status"] == "proposed"  # the same stroke part without the accelerometer's: a sensor
