"""Late body forces on the accelerometer (issue 16, session 12): the late scan, its clean floor, its limit.

    python scripts/latebody_eval.py stage CORPUS CACHE [I,J,...]    # detection stage, one pickle per bag
    python scripts/latebody_eval.py full CORPUS CACHE OUT [I,J,...]  # the same with the full diagnosis (JSON in OUT)
    python scripts/latebody_eval.py scan CACHE [CACHE ...]           # the late scan on every cached recording
    python scripts/latebody_eval.py inject CACHE [CACHE ...] [--white] [--direct]  # detectable amplitude (clean)
    python scripts/latebody_eval.py summary CORPUS OUT               # full verdicts (diagnose_outside_eval.py run)

``stage`` runs ``Diagnoser`` up to the located onset (``_locate_only``) and keeps, as plain data, what the
late scan needs: the accelerometer's residual series (latebody.accel_series), the force scan's element
responses on the accelerometer (forcescan.templates: the model's own response to 10 ms, 400 N boxes along
world x and y), touchdown, the key's row and the detection stage's result. ``scan`` prints per recording the
late scan's |Z|, start and change point against the key's onset (ms); on clean recordings its |Z| is the
floor ``latebody.LATE_Z`` must clear. ``inject`` adds the model's response to a horizontal box of P newtons,
100 ms long (linear in P: the element responses summed), at several starts after touchdown, along world x
and y, to each clean cached recording, and prints the share detected (|Z| >= LATE_Z, a box overlapping the
injected one) and detected with the start within 10 ms; ``--white`` replaces the residual by white noise of
the same variance (no model floor): the sensor noise's own limit; ``--direct`` injects only the direct part
P / m of the force (Eq. 7) along the body axis instead of the model's whole response (which holds the
contact transients' shifts, tens of m/s^2 for 300 N: not additive). (The injections' scan searches starts
within WIN_S of the injected one; the false alarms over every start are ``scan``'s clean figure.) Test effects on PYTHONPATH (test/).
"""
from __future__ import annotations

import json
import pickle
import sys
from pathlib import Path

import numpy as np
import yaml

STARTS_MS = (50, 200, 300)
AMPS_N = (100, 150, 200, 300, 500)
#: the injections' scan: starts within this of the injected one, s (the clean floor over every start is
#: ``scan``'s figure: a hit needs the box there and |Z| >= LATE_Z)
WIN_S = 0.1
LEN_S = 0.10
#: the lander's mass for the direct part of an injected force, kg (config/lander.yaml main body)
MASS_KG = 876.0


def stage(corpus: Path, cache: Path, which: str | None, out: Path | None = None) -> None:
    """The detection stage (or, with ``out``, the full diagnosis, its verdict JSON written there as
    scripts/diagnose_outside_eval.py run does) of the recordings ``which``, each cached in ``cache``."""
    import time

    from mars_lander_sim.diagnose.fitting import Diagnoser
    from mars_lander_sim.diagnose.forcescan import accel_channel
    from mars_lander_sim.diagnose.latebody import accel_series
    from mars_lander_sim.diagnose.locate import legs_involved

    cache.mkdir(parents=True, exist_ok=True)
    key = yaml.safe_load((corpus / "key.yaml").read_text())
    idx = [int(x) for x in which.split(",")] if which else range(len(key["recordings"]))
    for i in idx:
        e = key["recordings"][i]
        p = cache / f"{Path(e['bag']).name}.pkl"
        if p.exists():
            continue
        d = Diagnoser()
        d._locate_only = out is None
        c0 = time.process_time()
        d.fit(corpus / e["bag"])
        if out is not None:
            out.mkdir(parents=True, exist_ok=True)
            v = d.to_dict()
            v["_eval"] = {"cpu_s": time.process_time() - c0, "onset_changepoint": getattr(d, "onset_changepoint_", None)}
            (out / f"{Path(e['bag']).name}.json").write_text(json.dumps(v, indent=1, allow_nan=False, default=str))
        acc = accel_series(d)
        ft = d.force_templates_
        H = None
        if ft is not None:
            a = accel_channel(d)
            w = np.isin(ft[2][a], acc[0].t)
            H = np.nan_to_num(np.stack([h[a][w] for h in ft[1]]))   # (2E, T, 3) per newton
        row = {"key": e, "acc": acc, "H": H, "t_elem": None if ft is None else ft[4],
               "t_td": float(d.alignment_.t_touch_rec), "verdict": d.verdict_, "onset_s": d.onset_,
               "legs": legs_involved(d.mismatches_), "changepoint": getattr(d, "onset_changepoint_", None),
               "force_scan": getattr(d, "force_scan_", None), "onset_located_s": getattr(d, "onset_located_", None),
               "late_body": getattr(d, "late_body_", None)}
        p.write_bytes(pickle.dumps(row))
        print(i, e["effect"], d.verdict_, flush=True)


def _load(caches: list[str]) -> list[dict]:
    return [pickle.loads(p.read_bytes()) for c in caches for p in sorted(Path(c).glob("rec_*.pkl"))]


def scan(caches: list[str]) -> None:
    from mars_lander_sim.diagnose.latebody import LATE_Z, late_scan

    zc = []
    for r in _load(caches):
        e, t_td = r["key"], r["t_td"]
        ls = late_scan(r["acc"], t_td)
        on = e.get("onset_recording_s")
        err = "" if on is None or ls is None else f"err box {1e3 * (ls['t_box_s'] - on):+.1f} cp {1e3 * (ls['t_cp_s'] - on):+.1f} reported {1e3 * (ls['t0_s'] - on):+.1f} ms"
        clean = e["effect"] in (None, "no_effect")
        if clean and ls is not None:
            zc.append(ls["z"])
        print(f"{Path(e['bag']).name} {str(e['effect']):18s} {r['verdict']:8s} legs {str(r['legs']):10s} "
              f"Z {ls['z'] if ls else float('nan'):6.1f} box [{1e3 * (ls['t_box_s'] - t_td):.0f}, {1e3 * (ls['t1_s'] - t_td):.0f}] ms "
              f"truth {'-' if on is None else f'{1e3 * (on - t_td):.0f}'} ms {err}")
    if zc:
        print(f"clean: {len(zc)} recordings, late |Z| max {max(zc):.2f}, median {np.median(zc):.2f} (LATE_Z {LATE_Z})")


def inject(caches: list[str], white: bool, direct: bool = False) -> None:
    from mars_lander_sim.diagnose.detect import SignalSeries
    from mars_lander_sim.diagnose.latebody import LATE_Z, late_scan

    clean = [r for r in _load(caches) if r["key"]["effect"] in (None, "no_effect") and r["H"] is not None]
    rng = np.random.default_rng(0)
    print(f"{len(clean)} clean recordings x (world x, world y), {'white noise' if white else 'the recorded residual'}, "
          f"{'the direct part P / m' if direct else 'the model response'}; "
          f"share detected (|Z| >= {LATE_Z}) / detected with the start within 10 ms, per P (N), 100 ms box")
    print("  start  " + "  ".join(f"{P:>9d}" for P in AMPS_N))
    for s_ms in STARTS_MS:
        cells = []
        for P in AMPS_N:
            det = loc = n = 0
            for r in clean:
                E = r["H"].shape[0] // 2
                t_el = r["t_elem"]
                t0 = r["t_td"] + 1e-3 * s_ms
                a0 = int(np.argmin(np.abs(t_el - t0)))
                if a0 + 10 > E:
                    continue
                for axis in (0, 1):
                    if direct:  # the direct part alone: P / m along the body axis (Eq. 7), 5 ms edges
                        tau = r["acc"][0].t - float(t_el[a0])
                        h = np.zeros((tau.size, 3))
                        h[:, axis] = P / MASS_KG * np.clip(np.minimum(tau, LEN_S - tau) / 0.005, 0.0, 1.0)
                    else:
                        h = P * r["H"][axis * E + a0: axis * E + a0 + 10].sum(axis=0)     # (T, 3)
                    acc = []
                    for k, s in enumerate(r["acc"]):
                        base = rng.normal(0.0, np.sqrt(s.var)) if white else np.nan_to_num(s.r)
                        acc.append(SignalSeries(s.channel, s.signal, s.t, base + h[:, k], s.var, s.U, s.ramp_col))
                    t_true = float(t_el[a0])
                    ls = late_scan(acc, r["t_td"], starts=(t_true - WIN_S, t_true + WIN_S))
                    n += 1
                    hit = ls is not None and ls["z"] >= LATE_Z and ls["t0_s"] < t_true + LEN_S and ls["t1_s"] > t_true
                    det += hit
                    loc += hit and abs(ls["t0_s"] - t_true) <= 0.010
            cells.append(f"{det / max(n, 1):4.0%}/{loc / max(n, 1):4.0%}")
        print(f"  {s_ms:4d}ms " + "  ".join(f"{c:>9s}" for c in cells), flush=True)


def summary(corpus: Path, vd: Path) -> None:
    key = yaml.safe_load((corpus / "key.yaml").read_text())
    for e in key["recordings"]:
        p = vd / (Path(e["bag"]).name + ".json")
        if not p.exists():
            continue
        v = json.loads(p.read_text())
        sp = v.get("sparse_proposal") or {}
        lb = sp.get("late_body") or next((a.get("late_body") for a in sp.get("also") or [] if a.get("late_body")), None) or {}
        on = e.get("onset_recording_s")
        f = (lambda x, on=on: "-" if x is None or on is None else f"{1e3 * (x - on):+.1f}")
        before = lb.get("onset_before_s", v["onset_s"])
        print(f"{Path(e['bag']).name} {str(e['effect']):18s} leg {str(e.get('leg')):4s} {v['verdict']:12s} "
              f"legs {str(v.get('legs')):10s} onset err {f(v['onset_s'])} (before {f(before)}) ms "
              f"late body {lb.get('accepted')} Z {(lb.get('scan') or {}).get('z', float('nan')):.1f} "
              f"checks {lb.get('checks')} proposal {sp.get('status', '-')[:14]} {sp.get('share_out_of_sample')}")


if __name__ == "__main__":
    a = sys.argv[1:]
    if not a or a[0] not in ("stage", "full", "scan", "inject", "summary"):
        sys.exit(__doc__)
    if a[0] == "stage":
        stage(Path(a[1]), Path(a[2]), a[3] if len(a) > 3 else None)
    elif a[0] == "full":
        stage(Path(a[1]), Path(a[2]), a[4] if len(a) > 4 else None, Path(a[3]))
    elif a[0] == "scan":
        scan(a[1:])
    elif a[0] == "inject":
        inject([x for x in a[1:] if not x.startswith("--")], "--white" in a, "--direct" in a)
    else:
        summary(Path(a[1]), Path(a[2]))
