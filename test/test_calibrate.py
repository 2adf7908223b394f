"""The fidelity calibration (issue 14): design, candidates, resumable runs, likelihood."""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from mars_lander_sim.campaign import calibfit
from mars_lander_sim.campaign import calibrate as cal
from mars_lander_sim.campaign.config import load_campaign_config
from mars_lander_sim.cli.main import main as cli_main
from mars_lander_sim.common.errors import CampaignError, ConfigError
from mars_lander_terrain.errors import TerrainQueryError
from mars_lander_terrain.features import FeatureTerrain, crater_height
from mars_lander_terrain.surface import PlaneSurface


def test_shipped_design_and_factorial() -> None:
    d = cal.load_design()
    n = int(np.prod([len(v) for v in d.readings.values()]))
    assert len(cal.discrete_candidates(d)) == n
    first = next(iter(d.readings))
    opt = next(iter(d.readings[first]))
    fixed = cal.discrete_candidates(d, {first: opt})
    assert len(fixed) == n // len(d.readings[first])
    assert all(dict(c.choice)[first] == opt for c in fixed)
    pts = cal.lhs(8, dict(d.continuous), 1)
    for k, (lo, hi) in d.continuous.items():
        assert all(lo <= p[k] <= hi for p in pts)


def test_bad_design_is_one_config_line(tmp_path: Path) -> None:
    p = tmp_path / "d.yaml"
    p.write_text("terrain_seed: 1\nspread_seeds: [2]\nreadings: {}\nsurprise: 1\n")
    with pytest.raises(ConfigError, match="surprise"):
        cal.load_design(p)


def test_tied_and_unknown_dispersion_keys() -> None:
    cfg = load_campaign_config()
    d = cal._set_dispersion(cfg.dispersions, "tilt.sigma", 4.0)
    assert d.theta_y_deg.sigma == d.theta_z_deg.sigma == 4.0 and d.theta_x_deg == cfg.dispersions.theta_x_deg
    d = cal._set_dispersion(cfg.dispersions, "rate.sigma", 2.0)
    assert {d.omega_x_dps.sigma, d.omega_y_dps.sigma, d.omega_z_dps.sigma} == {2.0}
    with pytest.raises(CampaignError, match="unknown grid key"):
        cal._set_dispersion(cfg.dispersions, "v_q.mean", 1.0)


def test_crater_extent_reading() -> None:
    d = 2.0
    r = np.array([0.2, 0.9, 1.4])  # bowl, bowl, rim
    full, bowl = crater_height(r, d), crater_height(r, d, extent=0.5)
    assert full[2] > 0 and bowl[2] == 0.0 and np.array_equal(full[:2], bowl[:2])
    plane = PlaneSurface(0.0, 0.0, 0.0, 0.0, 0.0)
    t = FeatureTerrain(plane, [[0.0, 0.0, d]], [], (-5, 5, -5, 5), metadata={"crater_extent": 0.5})
    assert t.crater_extent == 0.5 and float(t.height(1.4, 0.0)) == 0.0
    assert float(t.local_surface((0.0, 0.0), 3.0).height(1.4, 0.0)) == 0.0  # kept in local copies
    t1 = FeatureTerrain(plane, [[0.0, 0.0, d]], [], (-5, 5, -5, 5))
    assert t1.crater_extent == 1.0 and float(t1.height(1.4, 0.0)) == pytest.approx(full[2])
    with pytest.raises(TerrainQueryError, match="crater_extent"):
        FeatureTerrain(plane, [[0.0, 0.0, d]], [], (-5, 5, -5, 5), crater_extent=2.0)


def test_candidate_configs_write_lander_and_preset(tmp_path: Path) -> None:
    from mars_lander_sim.campaign.engine import build_terrain, load_lander

    d = cal.load_design()
    choice = {name: list(opts)[-1] for name, opts in d.readings.items()}
    cand = cal.Candidate(tuple(choice.items()), (("v_x.mean", 2.2),))
    cfg, upd = cal.candidate_configs(d, cand, load_campaign_config(), tmp_path / "c")
    lander = load_lander(cfg)
    for key, value in upd.items():
        sec, field = key.split(".")
        got = getattr(getattr(lander, sec), field)
        assert (tuple(got) if isinstance(value, list) else got) == (tuple(value) if isinstance(value, list) else value)
    assert cfg.dispersions.v_x.mean == 2.2 and cfg.terrain_seed == d.terrain_seed
    extent = [o.terrain["crater_extent"] for n, o in ((n, d.readings[n][v]) for n, v in choice.items())
              if "crater_extent" in o.terrain]
    if extent:
        assert build_terrain(cfg).crater_extent == extent[0]


def _tiny_design(tmp_path: Path, com: float) -> cal.Design:
    d = cal.load_design()
    return d.model_copy(update={"readings": {"com_height": {
        "soles": cal.Option(), "raised": cal.Option(lander={"geometry.com_height": com})}}})


def test_run_design_resumes_and_refuses_other_physics(tmp_path: Path) -> None:
    d = _tiny_design(tmp_path, 1.0)
    cands = cal.discrete_candidates(d, {"com_height": "raised"})
    out = tmp_path / "cal"
    n = cal.run_design(d, cands, out, samples=2, batch_size=1, progress=False)
    assert n == 2
    assert cal.run_design(d, cands, out, samples=2, batch_size=1, progress=False) == 0
    cols = cal.load_candidate(out / cands[0].tag)
    assert cols is not None and cols["sample"].tolist() == [0, 1]
    for key in ("l_min", "psi_footpads", "a_max_accelerometer", "h_min_run", "h_min_1s"):
        assert np.all(np.isfinite(cols[key]))
    man = json.loads((out / cands[0].tag / "manifest.json").read_text())
    assert man["lander_overrides"] == {"geometry.com_height": 1.0}
    with pytest.raises(CampaignError, match="other physics"):
        cal.run_design(_tiny_design(tmp_path, 1.1), cands, out, samples=2, progress=False)
    res = calibfit.analyse_dir(d, out, with_table4=False)
    assert len(res["rows"]) == len(calibfit.post_combos(d))
    assert set(res["profile"]["psi_plane"]) == set(d.post_readings.psi_plane)


def test_rate_likelihood_peaks_at_the_paper_rate() -> None:
    def ll(k: int) -> float:
        s = {"n": 100, "k": {"overturning": k, "other": 0, "h_below_200": 1}}
        for m in calibfit.MEDIANS:
            s[m], s[m + "_se"] = calibfit.PAPER_ON[m], 1e-3
        return calibfit.loglik(s)["overturning"]
    values = [ll(k) for k in range(0, 15)]
    assert int(np.argmax(values)) == 5  # 5 of 100 = the paper's 5.0 %
    assert values[0] < values[5] - 2


def test_median_likelihood_uses_the_discrepancy() -> None:
    s = {"n": 100, "k": {"overturning": 5, "other": 0, "h_below_200": 1}}
    for m in calibfit.MEDIANS:
        s[m], s[m + "_se"] = calibfit.PAPER_ON[m] * 1.1, 0.0
    got = calibfit.loglik(s)
    for m in calibfit.MEDIANS:  # 10 % off with a 10 % discrepancy: one sigma
        sd = calibfit.DISCREPANCY * calibfit.PAPER_ON[m]
        assert got[m] == pytest.approx(-0.5 - np.log(sd * np.sqrt(2 * np.pi)))


def test_cli_needs_every_reading_fixed_for_a_stage(tmp_path: Path, capsys) -> None:
    assert cli_main(["calibrate", "paired", "--out", str(tmp_path), "--base", "com_height=soles"]) == 2
    assert "--base must fix every discrete reading" in capsys.readouterr().err
    assert cli_main(["calibrate", "discrete", "--out", str(tmp_path), "--base", "nope=1"]) == 2
    assert "unknown reading" in capsys.readouterr().err


def test_emulator_finds_the_parameter_that_matters() -> None:
    d = cal.load_design()
    keys = list(d.continuous)
    pts = cal.lhs(14, dict(d.continuous), 3)
    post = calibfit.post_combos(d)[0]
    rows = []
    for v in pts:
        u = (v[keys[0]] - d.continuous[keys[0]][0]) / (d.continuous[keys[0]][1] - d.continuous[keys[0]][0])
        s = {"n": 100, "overturning": 0.1 * u, "other": 0.005, "h_below_200": 0.006}
        s["k"] = {r: s[r] * 100 for r in calibfit.RATES}
        for m in calibfit.MEDIANS:
            s[m], s[m + "_se"] = calibfit.PAPER_ON[m] * (1.0 + 0.3 * (u - 0.5)), 1.0
        rows.append({"post": post, "values": v, "summary": s, "table4": None,
                     "loglik": calibfit.loglik(s)})
    em = calibfit.emulate(rows, d, post, n_search=2000, n_sobol=128)
    st = em["sobol"]["overturning"]["ST"]
    assert max(st, key=st.get) == keys[0] and st[keys[0]] > 0.8
    assert em["q2"]["L_min"] > 0.9
    lo, hi = d.continuous[keys[0]]
    assert abs(em["best"][keys[0]] - (lo + 0.5 * (hi - lo))) < 0.15 * (hi - lo)  # the paper's point
    other = em["region_2ll"][keys[1]]
    assert other[1] - other[0] > 0.5 * (d.continuous[keys[1]][1] - d.continuous[keys[1]][0])  # unidentified


def test_paired_summary_and_tables(tmp_path: Path) -> None:
    d = _tiny_design(tmp_path, 1.0)
    cands = cal.discrete_candidates(d, {"com_height": "soles"})
    out = tmp_path / "pair"
    assert cal.run_design(d, cands, out, samples=2, arms=(True, False), batch_size=2, progress=False) == 4
    res = calibfit.analyse_dir(d, out, with_table4=False)
    p = res["paired"][cands[0].tag]
    assert p["mcnemar"]["n"] == 2 and set(p["arms"]) == {"on", "off"}
    assert p["loglik_off"]["total"] < 0 and "h_below_200" not in p["loglik_off"]  # no off-arm H_min target
    text = calibfit.markdown(res)
    assert "Paired" in text and "exact McNemar" in text and cands[0].tag in text


def test_run_design_on_a_dask_cluster_writes_the_same_parts(tmp_path: Path) -> None:
    distributed = pytest.importorskip("distributed")
    d = _tiny_design(tmp_path, 1.0)
    cands = cal.discrete_candidates(d, {"com_height": "raised"})
    local, dask = tmp_path / "local", tmp_path / "dask"
    assert cal.run_design(d, cands, local, samples=2, batch_size=1, progress=False) == 2
    with distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=True,
                                  dashboard_address=None) as cluster:
        assert cal.run_design(d, cands, dask, samples=2, batch_size=1, progress=False,
                              scheduler=cluster.scheduler_address) == 2
    a, b = cal.load_candidate(local / cands[0].tag), cal.load_candidate(dask / cands[0].tag)
    assert a is not None and b is not None and a.keys() == b.keys()
    for key in a:
        np.testing.assert_array_equal(a[key], b[key], err_msg=key)


def test_unreachable_scheduler_is_one_campaign_error(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    pytest.importorskip("distributed")
    import mars_lander_sim.campaign.runner as runner

    monkeypatch.setattr(runner, "DASK_CONNECT_TIMEOUT_S", 1.0)
    d = _tiny_design(tmp_path, 1.0)
    with pytest.raises(CampaignError, match="cannot reach the Dask scheduler"):
        cal.run_design(d, cal.discrete_candidates(d, {"com_height": "raised"}), tmp_path / "x", samples=2,
                       progress=False, scheduler="tcp://127.0.0.1:9")
