"""The sparsity path of the proposals: scikit-learn's lasso with blocked cross-validation.

Folds are contiguous time blocks (the residual is correlated in time; random folds would leak),
so the cross-validated predictions are out of sample.
"""
from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]

#: Least out-of-sample share of the excess residual a proposal must reproduce.
MIN_SHARE = 0.5


def blocked_lasso(X: FloatArray, y: FloatArray, blocks: FloatArray, n_folds: int = 5,
                  intercept: bool = True, tol: float = 0.0) -> tuple[FloatArray, FloatArray, float]:
    """(coefficients on X's scale, cross-validated predictions, chosen alpha): lasso path with
    contiguous-block folds; the largest alpha (the sparsest law) whose CV sum of squares is within
    ``tol`` of the least (0: the least itself), refitted on all data. ``intercept`` False:
    columns scaled but not centred, y not centred (the law has no constant)."""
    import warnings

    from sklearn.exceptions import ConvergenceWarning
    from sklearn.linear_model import lasso_path

    with warnings.catch_warnings():  # a path point short of full convergence only costs its CV score
        warnings.simplefilter("ignore", ConvergenceWarning)
        return _blocked_lasso(lasso_path, X, y, blocks, n_folds, intercept, tol)


def _blocked_lasso(lasso_path: Any, X: FloatArray, y: FloatArray, blocks: FloatArray,
                   n_folds: int, intercept: bool = True, tol: float = 0.0) -> tuple[FloatArray, FloatArray, float]:
    c = 1.0 if intercept else 0.0
    mu, sd = c * X.mean(axis=0), X.std(axis=0)
    sd[sd == 0] = 1.0
    Xs = (X - mu) / sd
    ym = c * y.mean()
    alphas, _, _ = lasso_path(Xs, y - ym, alphas=30, eps=1e-3, max_iter=3000)
    ub = np.unique(blocks)
    fold = {b: i % n_folds for i, b in enumerate(ub)}
    f = np.array([fold[b] for b in blocks])
    err = np.zeros(len(alphas))
    preds = np.zeros((len(alphas), len(y)))
    for k in range(n_folds):
        tr, te = f != k, f == k
        mu_k, sd_k = c * X[tr].mean(axis=0), X[tr].std(axis=0)
        sd_k[sd_k == 0] = 1.0
        ytr_m = c * y[tr].mean()
        _, coefs, _ = lasso_path((X[tr] - mu_k) / sd_k, y[tr] - ytr_m, alphas=alphas, max_iter=3000)
        P = ((X[te] - mu_k) / sd_k) @ coefs + ytr_m          # (n_te, n_alphas)
        preds[:, te] = P.T
        err += ((P - y[te][:, None]) ** 2).sum(axis=0)
    best = int(np.flatnonzero(err <= err.min() + tol)[0])  # alphas run from large to small
    _, coefs, _ = lasso_path(Xs, y - ym, alphas=alphas[best:best + 1], max_iter=3000)
    w = coefs[:, 0] / sd
    return w, preds[best], float(alphas[best])
