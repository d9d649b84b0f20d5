"""The clutter-aware likelihood p(F_t | M_i) = p_c p_a p_s, equations 4-8 (paper II-G).

Each term is its own function so users can inspect and tune it (navigation vs.
architectural modelling):

* coverage, eq. 5: ``w_v |V_i|/|V| + w_c |C_i|/|C|``; with ``coverage_length_power`` p > 0
  each vertical-plane feature counts with weight length^p (p = 1: the share of the seen
  wall length that is explained), so a wall's long face outweighs a pillar's narrow one. **Missing feature kinds**: when a
  frame has no point-set features the point-set term is dropped and the weights are
  renormalised, so coverage = |V_i|/|V| (the paper's Fig. 4 table: M1 explains 2 of 4
  vertical features and has coverage 0.50); likewise with no vertical features,
  coverage = |C_i|/|C|. **Pooled** (``pooled_coverage``, the default): one share over
  both kinds, each feature weighing w_v or w_c times its seen length^p (a point set's:
  the extent of its points along their major axis), so one small point set no longer
  weighs w_c of the whole coverage (:func:`pooled_coverage`).
* error, eq. 6: the w-weighted RMS of the errors of the *explained* features (nan if none).
* accuracy, eq. 7: 0 if nothing is explained, else ``exp(-error^2 / (2 sigma^2))``.
* simplicity, eq. 8: ``1 / (1 + exp(gamma (|M_i|_t - n_max)))`` with |M_i|_t the number of
  the hypothesis' walls visible in frame t (psm.visibility).

**No features at all**: the frame carries no evidence; every term and the likelihood are 1
for every hypothesis and ``LikelihoodTerms.has_evidence`` is False (the filter skips the
update). With ``use_clutter = False`` every feature is explained (psm.explain), so coverage
is 1 and the accuracy covers all features: the paper's ablation.

The posteriors (II-G): :func:`bayes_update` (recursive, in log space), :func:`normalise` and
:func:`prune` -- the very functions the filter (psm.filter) runs.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple, Protocol

import numpy as np

from psmscene.config import LikelihoodConfig
from psmscene.frames import PointSetFeature, VerticalPlaneFeature
from psmscene.psm.explain import (
    Explanation,
    PreparedFeatures,
    WallArrays,
    explain_prepared,
    prepare_features,
)
from psmscene.psm.model import PSMHypothesis


class _HasFeatures(Protocol):
    vertical: list[VerticalPlaneFeature]
    point_sets: list[PointSetFeature]


def coverage(expl: Explanation, cfg: LikelihoodConfig) -> float:
    """p_c, eq. 5, with a missing feature kind dropped and the weights renormalised.

    The paper has w_v + w_c = 1; other weights are used as given (no normalisation)."""
    if not expl.use_clutter:
        return 1.0  # the ablation: every feature is explained (exactly 1, no rounding)
    nv, nc = expl.n_v, expl.n_c
    if expl.c_weight is not None:
        return pooled_coverage(expl, cfg)
    share_v = expl.n_v_explained / nv if nv else 0.0
    if nv and expl.v_weight is not None:
        total = float(expl.v_weight.sum())
        share_v = float(expl.v_weight[expl.v_explained].sum()) / total if total > 0 else 0.0
    if nv and nc:
        return cfg.w_v * share_v + cfg.w_c * expl.n_c_explained / nc
    if nv:
        return share_v
    if nc:
        return expl.n_c_explained / nc
    return 1.0


def pooled_coverage(expl: Explanation, cfg: LikelihoodConfig) -> float:
    """p_c of ``likelihood.pooled_coverage``: the explained share of all features, each
    weighing w_v or w_c times its seen length (``Explanation.v_weight`` / ``c_weight``, which
    prepare_features sets with pooled coverage on)."""
    wc = expl.c_weight
    assert wc is not None, "pooled coverage needs the point sets' weights"
    wv = np.ones(expl.n_v) if expl.v_weight is None else expl.v_weight
    total = cfg.w_v * float(wv.sum()) + cfg.w_c * float(wc.sum())
    if total <= 0.0:
        return 1.0 if expl.n_v + expl.n_c == 0 else 0.0
    done = cfg.w_v * float(wv[expl.v_explained].sum()) + cfg.w_c * float(wc[expl.c_explained].sum())
    return done / total


def rms_error(expl: Explanation, cfg: LikelihoodConfig) -> float:
    """error(F_t, M_i), eq. 6: weighted RMS error of the explained features (nan if none)."""
    ev = expl.v_error[expl.v_explained]
    ec = expl.c_error[expl.c_explained]
    den = cfg.w_v * len(ev) + cfg.w_c * len(ec)
    if den <= 0.0:
        return math.nan
    num = cfg.w_v * float(np.sum(ev * ev)) + cfg.w_c * float(np.sum(ec * ec))
    return math.sqrt(num / den)


def accuracy(expl: Explanation, cfg: LikelihoodConfig, error: float | None = None) -> float:
    """p_a, eq. 7: 0 if nothing is explained (the error of eq. 6 is nan), else
    exp(-error^2 / (2 sigma^2)). ``error``: :func:`rms_error` of ``expl`` if already known."""
    err = rms_error(expl, cfg) if error is None else error
    if math.isnan(err):
        return 0.0
    return math.exp(-(err * err) / (2.0 * cfg.sigma2))


def simplicity(visible_count: int, cfg: LikelihoodConfig) -> float:
    """p_s, eq. 8: 1 / (1 + exp(gamma (|M_i|_t - n_max))), evaluated without overflow."""
    z = cfg.gamma * (visible_count - cfg.n_max)
    if z >= 0.0:
        e = math.exp(-z)
        return e / (1.0 + e)
    return 1.0 / (1.0 + math.exp(z))


@dataclass(slots=True)
class LikelihoodTerms:
    """p(F_t | M_i) = coverage * accuracy * simplicity (eq. 4), term by term."""

    coverage: float
    accuracy: float
    simplicity: float
    error: float  # eq. 6, metres (nan if nothing explained)
    value: float  # the likelihood
    explanation: Explanation
    has_evidence: bool = True  # False: no features at all, value = 1 for every hypothesis


def as_prepared(
    features: PreparedFeatures | _HasFeatures, cfg: LikelihoodConfig
) -> PreparedFeatures:
    """``features`` as PreparedFeatures (from frames.FrameFeatures or anything with
    ``vertical`` and ``point_sets``)."""
    if isinstance(features, PreparedFeatures):
        return features
    return prepare_features(features.vertical, features.point_sets, cfg)


def likelihood(
    h: PSMHypothesis | WallArrays,
    features: PreparedFeatures | _HasFeatures,
    visible_count: int,
    cfg: LikelihoodConfig,
) -> LikelihoodTerms:
    """The likelihood of ``h`` for one frame (eq. 4-8). Prepare the features once per frame
    (:func:`psmscene.psm.explain.prepare_features`) when testing many hypotheses."""
    pf = as_prepared(features, cfg)
    expl = explain_prepared(h, pf, cfg)
    if pf.n_v == 0 and pf.n_c == 0:
        return LikelihoodTerms(1.0, 1.0, 1.0, math.nan, 1.0, expl, has_evidence=False)
    pc = coverage(expl, cfg)
    err = rms_error(expl, cfg)
    pa = accuracy(expl, cfg, err)
    ps = simplicity(visible_count, cfg)
    return LikelihoodTerms(pc, pa, ps, err, pc * pa * ps, expl)


class BayesResult(NamedTuple):
    """The outcome of :func:`bayes_update`."""

    log_posterior: np.ndarray  # normalised: logsumexp = 0 over the finite entries
    all_zero: bool  # every likelihood was 0 (or every prior dead): the prior was kept


def normalise(log_post: np.ndarray) -> np.ndarray:
    """``log_post`` shifted so that the logsumexp of its finite entries is 0 (II-G); the
    non-finite (dead) entries stay as they are, and an array without finite entries is
    returned unchanged."""
    lp = np.asarray(log_post, dtype=np.float64)
    finite = np.isfinite(lp)
    if not finite.any():
        return lp
    m = lp[finite].max()
    return lp - (m + math.log(float(np.exp(lp[finite] - m).sum())))


def bayes_update(
    log_posteriors: np.ndarray, likelihoods: np.ndarray, weight: float = 1.0
) -> BayesResult:
    """Recursive Bayesian update in log space (II-G): log p(M_i | F_1:t) =
    log p(M_i | F_1:t-1) + weight * log p(F_t | M_i), normalised. ``weight`` is the number
    of frames the observation stands for (1: the paper's update; more for a frame after lost
    ones, :class:`psmscene.frameclock.FrameClock`). A likelihood of 0 gives -inf (the
    hypothesis is dead). If the update would kill every hypothesis, the normalised prior is
    returned with ``all_zero`` True."""
    prior = np.asarray(log_posteriors, dtype=np.float64)
    lik = np.asarray(likelihoods, dtype=np.float64)
    if prior.shape != lik.shape:
        raise ValueError(f"shapes differ: {prior.shape} vs {lik.shape}")
    if np.any(lik < 0.0) or np.any(np.isnan(lik)):
        raise ValueError("likelihoods must be >= 0 and not nan")
    with np.errstate(divide="ignore"):
        post = prior + weight * np.log(lik)
    if not np.isfinite(post).any():
        return BayesResult(normalise(prior.copy()), True)
    return BayesResult(normalise(post), False)


def prune(log_post: np.ndarray, ratio: float) -> np.ndarray:
    """(N,) bool mask of hypotheses to keep: posterior >= ratio * the MAP posterior, and
    not dead (-inf)."""
    lp = np.asarray(log_post, dtype=np.float64)
    keep = np.isfinite(lp)
    if not keep.any():
        return keep
    return keep & (lp >= lp[keep].max() + math.log(ratio))
