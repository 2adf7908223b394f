"""The effect-visibility bound (diagnose/visibility.py, scripts/effect_visibility.py; issue 16).

A late vertical body-force box written through the plug-in API, at 2000 N and at 2 N, in one small
corpus: the bound must see the large one far above white noise, scale about linearly with the force
(the touchdown dynamics are nearly linear in a small extra force), start to show after the box
starts, stay mostly visible against the conditions' dispersion, and refuse a wrong effect list or a directory that is no corpus.
"""
from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pytest

from mars_lander_sim.common.errors import DiagnoseError
from mars_lander_sim.core.extensions.plugins import Param
from mars_lander_sim.diagnose.corpus import generate
from mars_lander_sim.diagnose.truth import TruthEffect
from mars_lander_sim.diagnose.visibility import effect_visibility


class _LateBox(TruthEffect):
    """F_z = A for t - t_first_contact in [0.15, 0.25) s (N, world z)."""

    name = "late_box_big"
    answer = "unexplained"
    params = (Param("A", "N", 0.0, 5000.0, 1000.0),)
    A = 2000.0

    @classmethod
    def draw(cls, rng: np.random.Generator) -> np.ndarray:
        return np.array([cls.A])

    def body_wrench(self, t: float, s: dict[str, Any]) -> tuple[np.ndarray, np.ndarray]:
        fn = np.asarray(s["pad_force"], dtype=float) @ np.asarray(self.ctx.normal, dtype=float)
        td = self.__dict__.setdefault("_td", np.full(fn.shape[0], np.inf))
        td[:] = np.where(np.isinf(td) & (fn.max(axis=1) > 1.0), t, td)
        on = ((t - td) >= 0.15) & ((t - td) < 0.25)
        F = np.zeros((fn.shape[0], 3))
        F[:, 2] = np.where(on, self.p("A"), 0.0)
        self.log(t, np.abs(F[:, 2]))
        return F, np.zeros_like(F)


class _LateBoxSmall(_LateBox):
    name = "late_box_small"
    A = 2.0


@pytest.fixture(scope="module")
def corpus(tmp_path_factory: pytest.TempPathFactory) -> Any:
    out = tmp_path_factory.mktemp("vis") / "c"
    generate(3, 251, out, effects=[_LateBox, _LateBoxSmall])
    return out


def test_visibility_sees_the_box_and_scales_with_it(corpus: Any) -> None:
    rows = {r["effect"]: r for r in effect_visibility(corpus, [_LateBox, _LateBoxSmall])}
    big, small = rows["late_box_big"], rows["late_box_small"]
    assert big["snr"] > 20.0                       # a 2 kN, 0.1 s box is far above white noise
    assert small["snr"] < big["snr"] / 100.0       # 1000x less force: well under 1/100 of the SNR
    assert big["snr_channels"]["accel"] > 0.0
    assert big["first_visible_s"] is not None and big["first_visible_s"] >= 0.14  # not before the box
    assert abs(big["key_onset_s"] - 0.15) < 0.01
    # a late box is not something an error in the touchdown conditions can mimic: most of it stays
    assert 0.5 * big["snr"] < big["snr_given_conditions"] <= big["snr"] * (1 + 1e-9)


def test_visibility_refuses_a_wrong_effect_list(corpus: Any, tmp_path: Any) -> None:
    with pytest.raises(DiagnoseError, match="order"):
        effect_visibility(corpus, [_LateBoxSmall, _LateBox])
    import subprocess
    import sys
    script = Path(__file__).resolve().parents[1] / "scripts" / "effect_visibility.py"
    r = subprocess.run([sys.executable, str(script), str(tmp_path)], capture_output=True, text=True)
    assert r.returncode == 2 and "no key.yaml" in r.stderr
    r = subprocess.run([sys.executable, str(script), str(corpus), "--truth-effect", "no_such"], capture_output=True, text=True)
    assert r.returncode == 2 and r.stderr.strip().count("\n") == 0 and "'no_such': no such truth effect" in r.stderr
