"""Where a one-leg strut friction and its rival binding differ: per signal, per time, per stroke phase.

    python scripts/strut_rival_split.py BAG [--extra pkg.mod:Class ...] [--json OUT]

Diagnoses BAG in full (``Diagnoser().fit``, ~1-2 CPU min), then re-simulates the nominal, the named
leg-local friction (strut_friction_legN at its fitted parameters) and every rival of the verdict's
check 3 (acceptance.rivals, at their fitted parameters), and prints
- chi^2 per signal (channel, signal) for each, and the named-minus-rival difference;
- the difference per 50 ms time block (localfit.BLOCK_S, the blocks of the rival's cross-validation),
  the largest ones, with the leg's recorded stroke and its rate there;
- the difference on the leg's strokes by stroke phase: the recorded stroke rate |dD/dt| (m/s, 10 ms
  central differences) in bins, and the stroke below / above the rival's D_b.
``--extra`` fits each further form (a plug-in Term class, its parameters from its nulls plus the
named F_c, c_v where it has them) by the candidates' least_squares stage (localfit.run_problems,
24 evaluations) and prints it beside the others: a quick test of a law before it enters the library.
"""
from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np


def _sum_by(x: np.ndarray, keys: list) -> dict:
    out: dict = {}
    for k, v in zip(keys, x):
        out[k] = out.get(k, 0.0) + float(v)
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("bag")
    ap.add_argument("--extra", nargs="*", default=[])
    ap.add_argument("--json")
    ap.add_argument("--truth", nargs="*", default=[],
                    help="PKG.MOD:CLASS=v1,v2,... : also simulate this effect at these parameters in the diagnosis' model")
    ap.add_argument("--pickle", help="save the fitted Diagnoser here (or load it, if the file exists)")
    a = ap.parse_args()
    from mars_lander_sim.core.extensions.plugins import load_term
    from mars_lander_sim.diagnose import zvector
    from mars_lander_sim.diagnose.fitting import Diagnoser
    from mars_lander_sim.diagnose.localfit import Problem, run_problems
    from mars_lander_sim.diagnose.sensors import LEG_RIVALS

    import pickle
    if a.pickle and Path(a.pickle).exists():
        d = pickle.loads(Path(a.pickle).read_bytes())
    else:
        d = Diagnoser()
        d.fit(Path(a.bag))
        if a.pickle:
            try:
                Path(a.pickle).write_bytes(pickle.dumps(d))
            except Exception as err:  # noqa: BLE001  (a Diagnoser that does not pickle: refit next time)
                print("not pickled:", err)
    v = d.to_dict()
    rf = (v.get("acceptance") or {}).get("rival_forms") or {}
    leg = rf.get("leg")
    name = v.get("best_candidate")
    print("verdict", v["verdict"], "best", name, "leg", leg, "reason", v.get("reason"))
    if leg is None or name is None:
        return
    st = d.fit_state_[name]
    models: dict[str, tuple[str, np.ndarray]] = {"named": (name, np.asarray(st.x, dtype=float))}
    rivals = {r.name: r for r in LEG_RIVALS[leg]}
    d.library_.update(rivals)
    for r in rf.get("rivals", []):
        rc = rivals[r["name"]]
        models[r["name"]] = (r["name"], np.array([r["params"][p.name] for p in rc.params]))
    extra_names: list[str] = []
    for spec in a.extra:
        cls = load_term(spec)
        d.library_[cls.name] = cls
        x0 = np.array([p.null for p in cls.params], dtype=float)
        named_p = dict(zip([p.name for p in d.library_[name].params], st.x))
        for j, p in enumerate(cls.params):
            if p.name in named_p:
                x0[j] = named_p[p.name]
        pr = Problem(cls.name, x0, np.array([p.lo for p in cls.params]), np.array([p.hi for p in cls.params]),
                     np.array([0.01 * p.scale for p in cls.params]))
        run_problems([pr], d._batch_z, {cls.name: np.array([p.scale for p in cls.params])}, max_nfev=24)
        print("extra", cls.name, dict(zip([p.name for p in cls.params], np.round(pr.x, 5))), "chi2 %.0f" % pr.chi2)
        models[cls.name] = (cls.name, np.asarray(pr.x, dtype=float))
        extra_names.append(cls.name)
    for spec in a.truth:
        path, _, vals = spec.partition("=")
        cls = load_term(path)
        d.library_[cls.name] = cls
        models["truth:" + cls.name] = (cls.name, np.array([float(x) for x in vals.split(",")]))
    zs = dict(zip(models, d._batch_z(list(models.values()))))
    zs["nominal"] = d._z_nominal
    labels = d._zsignals()
    times = zvector.ztimes(d)
    blocks = d._zblocks()
    n = len(labels)
    print("n", n, " ".join("%s %.0f" % (k, float(z @ z)) for k, z in zs.items()))
    per_sig = {k: _sum_by(z * z, labels) for k, z in zs.items()}
    sigs = sorted(per_sig["named"], key=lambda s: -abs(per_sig["named"][s] - min(per_sig[k][s] for k in zs if k != "nominal")))
    print("\nper signal chi^2 (largest named-minus-best-other first)")
    print("%-28s" % "signal", " ".join("%12s" % k[:12] for k in zs))
    for s in sigs[:16]:
        print("%-28s" % ("%s/%s" % s), " ".join("%12.0f" % per_sig[k][s] for k in zs))
    bind = [k for k in zs if k.startswith("strut_bind")]
    if not bind:
        return
    rb = bind[0]
    D_b = float(models[rb][1][1])
    dz = zs["named"] ** 2 - zs[rb] ** 2
    t0 = d.alignment_.t_touch_rec
    rec = d.recording_
    sc = rec.channels["strokes"]
    ssig = rec.profile.channels["strokes"].signals
    lj = [i for i, s in enumerate(ssig) if s.startswith(f"stroke_{leg}_")]
    D_leg = np.asarray(rec.signals("strokes"))[:, lj].max(axis=1)
    dt = float(np.median(np.diff(sc.t)))
    k = max(1, int(round(0.005 / dt)))
    vD = np.zeros_like(D_leg)
    vD[k:-k] = (D_leg[2 * k:] - D_leg[:-2 * k]) / (sc.t[2 * k:] - sc.t[:-2 * k])
    print("\nnamed - %s per 50 ms block (chi^2; + = the rival better), the leg's max stroke (mm), rate (m/s)" % rb)
    bsum = _sum_by(dz, list(blocks))
    for b in sorted(bsum):
        tb = t0 - 0.01 + 0.05 * b + 0.025
        i = int(np.clip(np.searchsorted(sc.t, tb), 0, len(sc.t) - 1))
        print("  block %2d t-td %+6.3f s  %+9.0f   D %6.2f mm  v %+7.3f" % (b, tb - t0, bsum[b], 1e3 * D_leg[i], vD[i]))
    chans = _sum_by(dz, [c for c, _ in labels])
    print("per channel:", {c: round(x) for c, x in chans.items()})
    on_leg = np.array([c == "strokes" and sg.startswith(f"stroke_{leg}_") for c, sg in labels])
    idx = np.clip(np.searchsorted(sc.t, times), 0, len(sc.t) - 1)
    vv, DD = np.abs(vD[idx]), D_leg[idx]
    print("\nthe leg's strokes by phase (named - rival chi^2, samples)")
    for lo, hi in ((0, 0.005), (0.005, 0.02), (0.02, 0.05), (0.05, 0.2), (0.2, 10)):
        for deep, lab in ((DD < D_b, "D<D_b"), (DD >= D_b, "D>=D_b")):
            m = on_leg & (vv >= lo) & (vv < hi) & deep
            print("  |v| %5.3f-%5.3f %-7s %+9.0f  n %5d" % (lo, hi, lab, float(dz[m].sum()), int(m.sum())))
    m = ~on_leg
    print("  not the leg's strokes: %+9.0f  n %d" % (float(dz[m].sum()), int(m.sum())))
    hm = np.array([c == "pose" and sg == "h_m" for c, sg in labels])
    show = ["nominal", "named", rb] + [k for k in zs if k.startswith("truth:") or k in extra_names]
    print("\npose/h_m residual (z) by 50 ms block, mean z then chi^2:", ", ".join(show))
    for b in sorted(bsum):
        m = hm & (blocks == b)
        if m.any():
            print("  block %2d  " % b + " ".join("%+7.2f" % zs[k][m].mean() for k in show) + "   "
                  + " ".join("%8.0f" % float(zs[k][m] @ zs[k][m]) for k in show))
    if a.json:
        np.savez(Path(a.json).with_suffix(".npz"), labels=np.array(["%s/%s" % s for s in labels]), times=times,
                 blocks=blocks, t_touch=t0, U=np.asarray(d._zbasis(), dtype=float), **{"z_" + k: z for k, z in zs.items()})
        Path(a.json).write_text(json.dumps({"per_signal": {k: {"%s/%s" % s: x for s, x in p.items()} for k, p in per_sig.items()},
                                            "blocks": {str(b): x for b, x in bsum.items()}, "n": n,
                                            "models": {k: [m_[0], list(map(float, m_[1]))] for k, m_ in models.items()}}, indent=1))


if __name__ == "__main__":
    main()
