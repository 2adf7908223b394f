"""The sensor-local glitch scan (sensorscan.py, session 17) on synthetic signals: fast, no simulation."""
from __future__ import annotations

import numpy as np
import pytest

from mars_lander_sim.common.errors import ConfigError
from mars_lander_sim.diagnose import sensorscan as ss
from mars_lander_sim.diagnose.boxsums import Stacked
from mars_lander_sim.diagnose.detect import SignalSeries


def _series(rng: np.random.Generator, n_sig: int = 3, T: int = 800, sigma: float = 0.3, m: int = 4,
            dt: float = 1e-3) -> list[SignalSeries]:
    t = np.arange(T) * dt
    U_common = rng.normal(size=(T, m)) * 0.0
    return [SignalSeries("accel", f"f_{'xyz'[j]}", t, rng.normal(0.0, sigma, T), np.full(T, sigma ** 2),
                         U_common.copy()) for j in range(n_sig)]


def test_white_noise_z_is_standard_normal() -> None:
    rng = np.random.default_rng(0)
    ser = _series(rng)
    Minv, w = ss.woodbury(ser)
    prof = ss.scan_signal(ser[0], np.zeros(len(ser[0].t)), Minv, w, 0.0, 0.6, (0.01,))
    z = prof["box"][0]
    assert abs(float(np.mean(z))) < 0.3
    # the 10 ms boxes overlap: each start's Z is still N(0, 1)
    assert 0.8 < float(np.std(z[::10])) < 1.2


def test_box_glitch_found_at_its_start_and_amplitude() -> None:
    rng = np.random.default_rng(1)
    ser = _series(rng)
    i0, n = 300, 20                      # 20 ms from 300 ms
    ser[1].r[i0:i0 + n] += 0.6           # 2 noise floors: Z = 2 sqrt(20) = 8.9
    ys = [np.zeros(len(s.t)) for s in ser]
    prof = ss.profile_max(ser, ys, 0.0, bins=(0.0, 0.2, 0.4, 10.0), span_s=0.6)
    h = max(prof["accel.f_y"], key=lambda g: abs(g.z))
    assert h.shape in ("box", "hold") and abs(h.t0 - 0.3) <= 0.0025
    assert abs(h.z) > 6.0
    if h.shape == "box":
        assert abs(h.amplitude - 0.6) < 0.25
    assert max(abs(g.z) for g in prof["accel.f_x"]) < 5.0


def test_hold_template_matches_a_data_hold() -> None:
    rng = np.random.default_rng(2)
    ser = _series(rng, n_sig=1, sigma=0.05)
    t = ser[0].t
    y = 5.0 * np.sin(2 * np.pi * 4.0 * t)             # the model's signal (m/s^2)
    i0, n = 400, 40
    ser[0].r[i0:i0 + n] += y[i0] - y[i0:i0 + n]        # the sensor reads y(t0) for 40 ms
    Minv, w = ss.woodbury(ser)
    z, amp, t0, L = ss.scan_signal(ser[0], y, Minv, w, 0.0, 0.6)["hold"]
    k = int(np.argmax(np.abs(z)))
    assert abs(t0[k] - 0.4) <= 0.003 and abs(amp[k] - 1.0) < 0.2 and abs(z[k]) > 20.0
    y_flat = np.zeros_like(y)                          # a constant signal: a hold changes nothing
    assert float(np.max(np.abs(ss.scan_signal(ser[0], y_flat, Minv, w, 0.0, 0.6)["hold"][0]))) == 0.0


def test_common_mode_is_not_a_one_signal_glitch() -> None:
    """A change that the uncertainty basis U spans (a common column on every signal) is whitened away."""
    rng = np.random.default_rng(3)
    ser = _series(rng)
    col = np.zeros((len(ser[0].t), 1))
    col[300:320, 0] = 3.0
    for s in ser:
        s.U = np.hstack([s.U, col])
        s.r = s.r + col[:, 0] * 1.0                      # c = 1 sigma of the common term, on every signal
    Minv, w = ss.woodbury(ser)
    zfree = ss.scan_signal(ser[0], np.zeros(len(ser[0].t)), Minv, w, 0.28, 0.32, (0.02,))["box"][0]
    assert float(np.max(np.abs(zfree))) < 5.0


def test_side_test_separates_one_signal_from_a_wrench() -> None:
    rng = np.random.default_rng(4)
    ser = _series(rng)
    T = len(ser[0].t)
    g = np.zeros(3 * T)
    g[T + 300:T + 330] = 1.0                              # the glitch on f_y only
    F = np.zeros((3 * T, 1))
    for j in range(3):                                    # a "force" shows on all three signals
        F[j * T + 300:j * T + 330, 0] = 1.0
    r_glitch = np.concatenate([s.r for s in ser]) + 1.5 * g
    r_force = np.concatenate([s.r for s in ser]) + 1.5 * F[:, 0]
    for r, side in ((r_glitch, True), (r_force, False)):
        ser2 = [SignalSeries(s.channel, s.signal, s.t, r[j * T:(j + 1) * T], s.var, s.U) for j, s in enumerate(ser)]
        test = ss.side_test(Stacked.of(ser2), g, F)
        assert ss.sensor_side(test) is side
        # the glitch's own |Z| is the scan's (the same Sigma^-1): 1.5 / 0.3 sqrt(30) = 27 plus noise
        Minv, w = ss.woodbury(ser2)
        z = ss.scan_signal(ser2[1], np.zeros(T), Minv, w, 0.3, 0.3, (0.03,))["box"][0]
        assert test["z_glitch"] == pytest.approx(abs(float(z[0])), rel=1e-6)


def test_shipped_floor_is_calibrated() -> None:
    null = ss.load_null()
    assert null.profile == "drop_rig" and null.target_rate == pytest.approx(0.01)
    assert {"accel", "stroke", "pose_pos", "pose_att"} <= set(null.threshold)
    assert all(len(v) == len(null.bins_s) - 1 and min(v) > 5.0 for v in null.threshold.values())
    assert "clean" in null.calibration


def test_bad_floor_file(tmp_path) -> None:
    p = tmp_path / "f.yaml"
    p.write_text("profile: drop_rig\nbins_s: [0, 1]\nlengths_s: [0.01]\nthreshold: {accel: [6.0]}\nbogus: 1\n")
    with pytest.raises(ConfigError, match="bogus"):
        ss.load_null(p)


@pytest.mark.slow
@pytest.mark.timeout(1800)  # a corpus of 2 at the truth's step and one whole diagnosis: ~60 CPU s, minutes at load
def test_accel_hold_is_unexplained_and_found_by_the_scan(tmp_path) -> None:
    """One whole diagnosis: an accelerometer f_y hold of 40 ms from 150 ms after touchdown (development
    seed 260, recording 1 of a clean / hold corpus) is answered unexplained, and the sensor scan finds
    a hold on accel.f_y, its start within 10 ms (~60 CPU s). At this size the other detectors flag it
    too, so the scan's sensor-side test (12 runs) is not run: the verdict does not rest on it."""
    import yaml

    from mars_lander_sim.diagnose.corpus import generate
    from mars_lander_sim.diagnose.fitting import Diagnoser
    from outside_dev_effects17s import AccelHold

    class FixedHold(AccelHold):
        name = "accel_hold_fixed"

        @classmethod
        def draw(cls, rng: np.random.Generator) -> np.ndarray:
            return np.array([0.15, 0.04, 2.0])

    key = yaml.safe_load(generate(2, 260, tmp_path / "c", effects=[FixedHold]).read_text())
    e = key["recordings"][1]
    d = Diagnoser().fit(tmp_path / "c" / e["bag"])
    v = d.to_dict()
    assert v["verdict"] == "unexplained"
    sc = v["sensor_scan"]
    assert (sc["channel"], sc["signal"]) == ("accel", "f_y") and sc["shape"] == "hold" and sc["detected"]
    assert sc["sensor_side"] is None and "not_judged" in sc and not sc["added"]
    # the scan's own start; at this size (|Z| 93) the other detectors flag all three axes too, so the
    # verdict is the fit's and its onset onset.py's (+14 ms, measured): the scan only annotates it
    t_td = d.alignment_.t_touch_rec
    assert abs(sc["box_s"][0] - e["onset_recording_s"]) <= 0.010 and sc["box_after_touchdown_s"][0] == pytest.approx(
        sc["box_s"][0] - t_td)
