"""Exact config forms of the candidates that stand for a plain change of the lander config.

A true mass error, CoM offset or footpad friction is a change of ``mass.main_body``,
``mass.com_offset`` or ``contact.mu``; the library writes each as a model extension so that a
whole grid runs as one batch (candidates.py: -dm f; Newton-Euler about the shifted CoM from the
lagged pad forces; a friction force d_mu F_n from the lagged pad force). Those extensions are
first-order approximations of the config change: measured on the seed 4-6 benchmarks, a CoM
offset fitted as the extension left 68 % of the window's excess, a friction change fitted as
the extension was refitted without the pose and made the pose worse than the nominal.

Here the leading config-equivalent candidates are refitted **in their exact form**: the term's
``config_equivalent(cfg, params)`` applied to the diagnosis config and simulated without any
extension (one sample per parameter row: the kernel's parameters are one vector per batch),
from the extension's optimum, by the same ``least_squares`` stage (localfit.py, ``CONFIG_NFEV``
evaluations, each with its forward-difference rows). The exact form replaces the extension's
fit in the ranking when its chi^2 is lower; from then on every residual the decision asks for
under that name (the acceptance's held-out refits, the rivals' comparison) is simulated in the
exact form too (``Diagnoser._batch_z`` sends those rows here).
"""
from __future__ import annotations

import math
from typing import Any

import numpy as np

from mars_lander_sim.diagnose.localfit import Problem, robust_cov
from mars_lander_sim.diagnose.simchannels import SimRun, run_terms

#: Candidates polished: those within this factor of the best chi^2 ...
POLISH_RATIO = 4.0
#: ... at most this many (each costs (2k + 1) x (ITERATIONS + 1) batched sample-runs).
POLISH_MAX = 3
#: Of those, config-equivalent ones refitted in the exact form (single-sample simulations,
#: ~0.1 s each when the machine is idle) ...
CONFIG_MAX = 2
#: ... by this many polish iterations from the polished extension's optimum.
CONFIG_ITERATIONS = 3


def has_config_form(cls: Any) -> bool:
    """True when the candidate stands for a plain config change (``config_equivalent``)."""
    return callable(getattr(cls, "config_equivalent", None))


def config_cfg(d: Any, name: str, theta: np.ndarray) -> Any:
    """The diagnosis config with candidate ``name``'s config change at parameters theta."""
    cls = d.library_[name]
    return cls.config_equivalent(d.cfg_run_, {p.name: float(v) for p, v in zip(cls.params, theta)})


def config_run(d: Any, name: str, theta: np.ndarray) -> SimRun:
    """One simulated sample of the exact form (no extension), the diagnosis' conditions and plane."""
    return run_terms(config_cfg(d, name, theta), d.cond_, d.plane_, [], 1)


def config_z(d: Any, rows: list[tuple[str, np.ndarray]]) -> list[np.ndarray]:
    """Normalised residual vectors (Diagnoser._zvec) of exact-form rows (name, theta), one
    simulation each; a row this fit has already simulated in its exact form is read from the
    Diagnoser's cache (``_zcache``, the key Diagnoser._batch_z gives an exact-form row)."""
    cache = getattr(d, "_zcache", None)
    out = []
    for name, th in rows:
        th = np.asarray(th, dtype=float)
        key = (name, True, th.tobytes())
        z = None if cache is None else cache.get(key)
        if z is None:
            z = d._zvec(d._pred(config_run(d, name, th), 0))
            if cache is not None:
                cache[key] = z
        out.append(z.copy())
    return out


def _entry_update(d: Any, r: dict[str, Any], x: np.ndarray, z: np.ndarray, J: np.ndarray, chi2: float,
                  form: str) -> None:
    """Replace ranking entry r's fit (as fitting._fit_candidates writes it) and d.fit_state_."""
    cls = d.library_[r["name"]]
    k, n = len(cls.params), d.n_resid_
    cov = robust_cov(J, z, d._zblocks(), d._zbasis(), _groups(d))
    std = np.sqrt(np.maximum(np.diag(cov), 0.0))
    r.update(chi2=float(chi2), bic=float(chi2 + k * math.log(n)), aic=float(chi2 + 2 * k),
             params={p.name: float(v) for p, v in zip(cls.params, x)},
             param_std={p.name: float(s) for p, s in zip(cls.params, std)}, param_cov=cov.tolist(), form=form)
    pr = Problem(r["name"], x.copy(), np.array([p.lo for p in cls.params]), np.array([p.hi for p in cls.params]),
                 np.array([0.01 * p.scale for p in cls.params]))
    pr.x, pr.z, pr.J, pr.chi2 = x.copy(), z, J, float(chi2)
    d.fit_state_[r["name"]] = pr


def refine(d: Any) -> list[str]:
    """The final stage of the fit, for the leading candidates of ``d.ranking_``.

    1. Polish (polish.py: wide central differences) every refined candidate within
       ``POLISH_RATIO`` of the best chi^2, at most ``POLISH_MAX``, side by side.
    2. Refit the config-equivalent ones among them (at most ``CONFIG_MAX``) in their exact form,
       from the polished optimum, by the same polish with exact-form rows (one simulation each).
    Each entry whose chi^2 falls gets the new fit (chi^2, BIC, AIC, parameters, covariance,
    ``d.fit_state_``; ``form`` "extension" or "config", ``chi2_local`` the local stage's); an
    exact form that wins joins ``d.config_form_``. Returns the names refitted in the exact form."""
    from mars_lander_sim.diagnose.polish import polish_all

    d.config_form_ = set(getattr(d, "config_form_", set()))
    if not d.ranking_:
        return []
    best = min(r["chi2"] for r in d.ranking_)
    lead = [r for r in sorted(d.ranking_, key=lambda r: r["chi2"])
            if r.get("refined") and r["chi2"] <= POLISH_RATIO * max(best, 1e-12)][:POLISH_MAX]
    starts = [(r["name"], d.library_[r["name"]], np.array([r["params"][p.name] for p in d.library_[r["name"]].params]))
              for r in lead]
    for r, (x, z, J, c) in zip(lead, polish_all(starts, d._batch_z)):
        r["chi2_local"] = float(r["chi2"])
        if c < r["chi2"]:
            _entry_update(d, r, x, z, J, c, "extension")
    todo = [r for r in lead if has_config_form(d.library_[r["name"]])][:CONFIG_MAX]
    if todo:
        starts = [(r["name"], d.library_[r["name"]], np.array([r["params"][p.name] for p in d.library_[r["name"]].params]))
                  for r in todo]
        for r, (x, z, J, c) in zip(todo, polish_all(starts, lambda rows: config_z(d, rows), CONFIG_ITERATIONS)):
            r["chi2_extension"] = float(r["chi2"])
            if c < r["chi2"]:
                _entry_update(d, r, x, z, J, c, "config")
                d.config_form_.add(r["name"])
    d.ranking_.sort(key=lambda r: r["bic"])
    return [r["name"] for r in todo]


def _groups(d: Any) -> np.ndarray:
    from mars_lander_sim.diagnose import zvector

    return zvector.zgroups(d)
