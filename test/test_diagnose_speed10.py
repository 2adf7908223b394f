"""Session 10's diagnosis-speed levers (issue 13): the screening model of the grid and the linear
starts (grid.screen_z), and the tolerant verdict check (scripts/check_diagnose_verdicts.py)."""
from __future__ import annotations

import importlib.util
import json
from pathlib import Path
from typing import Any

import numpy as np

from mars_lander_sim.diagnose import grid

ROOT = Path(__file__).resolve().parents[1]


class _Null:
    null = 0.0


class _Phys:
    """A physical stand-in term (grid.screen_z asks whether it is sensor-only, a physics hook, and
    for its null parameters)."""

    params = (_Null(),)

    def body_wrench(self) -> None:
        pass


class _Cfg:
    """A stand-in config: with_updates records the screening model's fields."""

    def __init__(self, fields: dict[str, Any] | None = None) -> None:
        self.fields = fields or {}

    def with_updates(self, **dotted: Any) -> "_Cfg":
        return _Cfg({**self.fields, **dotted})


class _Diag:
    """The part of a Diagnoser that grid.screen_z uses. A row's vector on a model is
    base(model) + theta * gain(model); the full model's nominal is base(full)."""

    def __init__(self) -> None:
        self.screen_dt = 1e-4
        self.cfg_run_ = _Cfg()
        self.library_ = {"phys": _Phys}
        self._zscreen: dict[Any, np.ndarray] = {}
        self._z_nominal = self._model_z(self.cfg_run_, 0.0)
        self.sim_rows: list[tuple[str, list[float]]] = []
        self.full_rows: list[str] = []

    @staticmethod
    def _model_z(cfg: _Cfg, theta: float) -> np.ndarray:
        screen = bool(cfg.fields)
        base = np.array([1.0, 2.0, 3.0]) + (0.5 if screen else 0.0)
        gain = np.array([1.0, -1.0, 2.0]) * (1.1 if screen else 1.0)
        return base + theta * gain

    def _batch_z_sim(self, rows: list[tuple[str, np.ndarray]]) -> list[np.ndarray]:
        self.sim_rows += [(nm, list(th)) for nm, th in rows]
        return [self._model_z(self.cfg_run_, float(th[0])) for _nm, th in rows]

    def _batch_z(self, rows: list[tuple[str, np.ndarray]]) -> list[np.ndarray]:
        self.full_rows += [nm for nm, _ in rows]
        return [self._model_z(_Cfg(), float(th[0])) for _nm, th in rows]


def test_screen_z_shifts_onto_the_full_nominal_and_keeps_differences() -> None:
    """A null row gives the full model's nominal exactly; a difference of two rows is the
    screening model's; the config is the screening one only during the run; rows are cached."""
    d = _Diag()
    rows = [("phys", np.array([0.0])), ("phys", np.array([2.0])), ("phys", np.array([2.0]))]
    z = grid.screen_z(d, rows)
    assert np.array_equal(z[0], d._z_nominal)
    assert np.allclose(z[1] - z[0], 2.0 * np.array([1.0, -1.0, 2.0]) * 1.1)
    assert np.array_equal(z[1], z[2])
    assert d.cfg_run_.fields == {} and d._screen_cfg.fields == {"sim.dt_impact": 1e-4, "sim.fine_scheme": "sdirk2"}
    assert d.sim_rows == [("phys", [0.0]), ("phys", [2.0])] and d.full_rows == []  # the null row once
    z2 = grid.screen_z(d, [("phys", np.array([2.0]))])  # cached: no new simulation
    assert np.array_equal(z2[0], z[1]) and len(d.sim_rows) == 2


def test_screen_z_sends_sensor_only_and_config_form_rows_to_the_full_model() -> None:
    class _Sensor:
        def sensor(self) -> None:
            pass

    d = _Diag()
    d.library_["sens"] = _Sensor
    d.library_["exact"] = _Phys
    d.config_form_ = {"exact"}
    z = grid.screen_z(d, [("sens", np.array([1.0])), ("phys", np.array([1.0])), ("exact", np.array([1.0]))])
    assert d.full_rows == ["sens", "exact"] and d.sim_rows == [("phys", [0.0]), ("phys", [1.0])]  # + the null row
    assert np.array_equal(z[0], d._model_z(_Cfg(), 1.0)) and np.array_equal(z[2], z[0])
    assert not np.array_equal(z[1], z[0])


def test_screen_config_is_the_cheaper_valid_model() -> None:
    """The screening config of the real lander config validates, halves the impact step and
    changes nothing else of ``sim`` but the fine scheme."""
    from mars_lander_sim.core.config import load_lander_config

    cfg = load_lander_config()
    s = grid.screen_config(cfg, 1e-4)
    assert s.sim.dt_impact == 1e-4 and s.sim.fine_scheme == "sdirk2"
    a, b = cfg.sim.model_dump(), s.sim.model_dump()
    assert {k for k in a if a[k] != b[k]} == {"dt_impact", "fine_scheme"}


def _checker() -> Any:
    spec = importlib.util.spec_from_file_location("check_diagnose_verdicts", ROOT / "scripts" / "check_diagnose_verdicts.py")
    assert spec is not None and spec.loader is not None
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def _verdict(**over: Any) -> dict[str, Any]:
    v: dict[str, Any] = {
        "verdict": "strut_friction", "named": "strut_friction", "best_candidate": "strut_friction",
        "alternatives": [], "ambiguous": [], "legs": [2], "mismatches": [{"channel": "accel", "signal": "a_x"}],
        "force_scan": {"added": False}, "sparse_proposal": None, "joint_order": None,
        "params": {"F_c": 580.0, "c_v": 2855.0}, "param_std": {"F_c": 64.0, "c_v": 62.0},
        "acceptance": {"ok": True, "holdout": [{"held_out": "accel", "failed": False}]},
        "onset_s": 470.470, "onset_located_s": 470.470, "chi2_nominal": 1.0}
    v.update(over)
    return v


def test_tolerant_check_passes_moves_within_the_rule_and_fails_each_break(tmp_path: Path) -> None:
    mod = _checker()
    b = _verdict()
    ok = _verdict(params={"F_c": 630.0, "c_v": 2800.0}, param_std={"F_c": 1.0, "c_v": 1.0}, onset_s=470.4715)
    assert mod.tolerant_diffs(b, ok) == []
    breaks = {
        "parameter F_c": _verdict(params={"F_c": 650.0, "c_v": 2855.0}),
        "onset_s": _verdict(onset_s=470.4725),
        "decision acceptance.holdout[accel].failed": _verdict(acceptance={"ok": True, "holdout": [{"held_out": "accel", "failed": True}]}),
        "alternatives": _verdict(alternatives=["mass_error"]),
        "legs": _verdict(legs=[3]),
        "verdict": _verdict(verdict="unexplained", named=None),
    }
    for key, a in breaks.items():
        diffs = mod.tolerant_diffs(b, a)
        assert any(x.startswith(key) for x in diffs), (key, diffs)
    for side, v in (("old", b), ("new", breaks["onset_s"])):
        (tmp_path / side).mkdir()
        (tmp_path / side / "rec_001.json").write_text(json.dumps(v))
    lines, bad = mod.compare(tmp_path / "old", tmp_path / "new", tolerant=True)
    assert bad == 1 and lines[-1] == "0/1 unchanged (--tolerant)"
    lines, bad = mod.compare(tmp_path / "old", tmp_path / "new")  # the default mode ignores the onset
    assert bad == 0
