"""Reports of a diagnosis: words, a table, a plot, and the improved model as YAML.

The improved model is two files: ``improved_lander.yaml`` (the lander config, loadable by
``load_lander_config``, so ``mars-lander land --config`` and ``mars-lander campaign --lander``
take it; a named term that stands for a plain config change, ``config_equivalent``, is written
into it) and ``model_extensions.yaml`` (any other named term as ``{plugin: pkg.module:Class,
params: {...}}``, extfile.py), which ``land`` and ``campaign`` take with ``--extensions``.
"""
from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np

from mars_lander_sim.core.extensions.extfile import extension_entry, write_extensions
from mars_lander_sim.core.extensions.plugins import is_sensor_only
from mars_lander_sim.common.errors import DiagnoseError


def _fmt(v: float | None, unit: str = "") -> str:
    if v is None or (isinstance(v, float) and not np.isfinite(v)):
        return "-"
    return f"{v:.4g}{(' ' + unit) if unit else ''}"


def text_report(d: Any) -> str:
    """The report of a fitted Diagnoser in words and a table."""
    t_td = d.alignment_.t_touch_rec
    lines = [f"Recording {d.recording_.source or '(in memory)'} (profile {d.recording_.profile.name}, "
             f"channels: {', '.join(sorted(d.recording_.channels))})",
             f"Touchdown at {t_td:.4f} s on the recording clock (detected on {d.alignment_.detect_channel}); "
             f"clock offset recording - simulation = {d.alignment_.offset:.4f} s."]
    if d.verdict_ == "none":
        lines.append("No mismatch above the noise floor: the nominal model explains this recording.")
        for m in getattr(d, "weak_mismatches_", []):
            lines.append(f"  (uncorroborated: {m.channel}/{m.signal} from {m.onset - t_td:+.3f} s to {m.end - t_td:+.3f} s, "
                         f"score {m.peak_score:.1f}, alone and below twice the threshold)")
    else:
        w0, w1 = d.window_
        chans = sorted({m.channel for m in d.mismatches_})
        legs = sorted({m.leg for m in d.mismatches_ if m.leg is not None})
        lines.append(
            f"Mismatch from {w0 - t_td:+.3f} s to {w1 - t_td:+.3f} s after touchdown in {', '.join(chans)}"
            + (f" (legs {', '.join(map(str, legs))})" if legs else "")
            + f"; strongest: {max(d.mismatches_, key=lambda m: m.peak_score).signal} at "
            f"{max(m.peak_score for m in d.mismatches_):.1f} x its noise-and-model floor.")
        if d.verdict_ == "named":
            b = d.best_
            ps = ", ".join(f"{k} = {_fmt(v, b['units'][k])} +- {_fmt(b['param_std'][k])}" for k, v in b["params"].items())
            lines.append(f"Missing physics: {b['name']} ({ps}). It removes {100 * (1 - d.explained_ratio_):.0f} % "
                         f"of the excess chi^2 (BIC {b['bic']:.1f} vs nominal {d.chi2_nominal_:.1f}).")
            lines.append("Equation: " + " ".join(b["equation"].split()))
            if is_sensor_only(d.library_[b["name"]]):
                lines.append("The lander model is right; the sensor is not: this term changes only what a "
                             "recorded channel reads (its improved model leaves the physics as it is).")
            for alt in d.alternatives_:
                r = next(x for x in d.ranking_ if x["name"] == alt)
                lines.append(f"Nearly as good: {alt} (chi^2 {r['chi2']:.1f}, {100 * (r['chi2'] / b['chi2'] - 1):+.1f} %): "
                             "this recording hardly tells the two apart; a second recording (--check) or "
                             "another channel would.")
        elif d.verdict_ == "ambiguous":
            names = ", ".join(getattr(d, "ambiguous_", []))
            lines.append(f"Ambiguous: {names} each explain it, and the recording cannot tell them apart "
                         "out of sample (held-out time blocks); none is named. A second recording "
                         "(--check) or another channel would.")
        else:
            lines.append("No candidate of the library explains it (best: "
                         f"{d.ranking_[0]['name']}, leaves {100 * max(d.explained_ratio_, 0):.0f} % of the excess).")
            sp = d.sparse_ or {}
            for term in sp.get("terms", []):
                lines.append(f"  proposed from the residual: {term['equation']}  (out of sample "
                             f"{100 * term['share_out_of_sample']:.0f} % of the excess, rms {term['rms_force_N']:.1f} N)")
            if sp.get("status") != "proposed":
                lines.append(f"  no term proposed: {sp.get('status')}")
        lines.append("")
        lines.append(f"{'candidate':24s} {'k':>2s} {'chi2':>12s} {'BIC':>12s}  parameters")
        for r in d.ranking_:
            ps = ", ".join(f"{k}={_fmt(v)}" for k, v in r["params"].items())
            if r.get("insensitive"):
                ps = "(no effect on this recording: not fitted)"
            lines.append(f"{r['name']:24s} {r['k']:2d} {r['chi2']:12.1f} {r['bic']:12.1f}  {ps}")
    lines.append("")
    lines.append(f"{'channel':8s} {'signal':12s} {'noise':>10s} {'rms before':>11s} {'rms after':>10s}  unit")
    for r in d.rms_table():
        mark = " *" if r["mismatch"] else ""
        lines.append(f"{r['channel']:8s} {r['signal']:12s} {_fmt(r['noise']):>10s} {_fmt(r['rms_before']):>11s} "
                     f"{_fmt(r['rms_after']):>10s}  {r['unit']}{mark}")
    lines.append("(* = mismatching signal; rms over the mismatch window)")
    return "\n".join(lines)


def plot(d: Any, path: str | Path) -> Path:
    """Residual before/after per channel, normalised by the noise floor, mismatch window shaded."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    names = sorted(d.residuals_before_)
    fig, axes = plt.subplots(len(names), 1, figsize=(9, 2.6 * len(names)), sharex=True, squeeze=False)
    t_td = d.alignment_.t_touch_rec
    for ax, name in zip(axes[:, 0], names):
        t = d.recording_.channels[name].t - t_td
        sig = d.alignment_.sigma[name]
        for j, s in enumerate(d.recording_.profile.channels[name].signals):
            ax.plot(t, d.residuals_before_[name][:, j] / sig[j], lw=0.7, label=f"{s} before")
            if d.residuals_after_ is not None:
                ax.plot(t, d.residuals_after_[name][:, j] / sig[j], lw=0.7, ls="--", label=f"{s} after")
        if d.window_ is not None:
            ax.axvspan(d.window_[0] - t_td, d.window_[1] - t_td, color="0.9", zorder=0)
        ax.set_ylabel(f"{name}\nresidual / noise")
        ax.legend(fontsize=6, ncol=4, loc="upper right")
    axes[-1, 0].set_xlabel("time after touchdown, s")
    title = d.verdict_ if d.verdict_ != "named" else f"named: {d.best_['name']}"
    fig.suptitle(f"{Path(d.recording_.source).name}: {title}")
    fig.tight_layout()
    p = Path(path)
    fig.savefig(p, dpi=110)
    plt.close(fig)
    return p


def check_out_dir(out: str | Path, source: str | Path) -> None:
    """DiagnoseError when ``out`` is the input bag or inside it (the tool never writes into its input)."""
    o, src = Path(out).resolve(), Path(source).resolve()
    if src.is_file():
        src = src.parent
    if o == src or src in o.parents:
        raise DiagnoseError(f"--out {out} is inside the input bag {source}; the tool never writes into its input")


def write_outputs(d: Any, out_dir: str | Path, source: str | Path | None = None) -> dict[str, str]:
    """Write report.txt, verdict.json, residuals.png and, when a term is named, the improved model.

    Refuses to write into the input bag's directory.
    """
    from mars_lander_sim.core.config import dump_lander_config

    out = Path(out_dir)
    if source is not None:
        check_out_dir(out, source)
    out.mkdir(parents=True, exist_ok=True)
    files = {"report": out / "report.txt", "json": out / "verdict.json", "plot": out / "residuals.png"}
    files["report"].write_text(d.report() + "\n")
    files["json"].write_text(json.dumps(d.to_dict(), indent=1, allow_nan=False) + "\n")
    plot(d, files["plot"])
    if d.verdict_ == "named":
        cls = d.library_[d.best_["name"]]
        cfg = d.cfg_base_  # the user's lander, not the rig numerics
        as_config = callable(getattr(cls, "config_equivalent", None))
        if as_config:  # the term stands for a plain config change: write it as one
            cfg = cls.config_equivalent(cfg, d.best_["params"])
        files["lander"] = dump_lander_config(cfg, out / "improved_lander.yaml")
        entries = [] if as_config else [extension_entry(cls, d.best_["params"], d.best_["param_std"])]
        files["extensions"] = write_extensions(out / "model_extensions.yaml", entries)
    return {k: str(v) for k, v in files.items()}
