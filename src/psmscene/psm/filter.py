"""The on-line generate-and-test loop over a bounded set of PSM hypotheses (paper II-E-G).

Per frame: refine every hypothesis with the frame's vertical-plane features (II-E);
repair the ones that hide observed free space (openings, shorter or removed walls) and
drop the originals, which are physically impossible; every ``children_every`` frames — or
at once when the MAP leaves a long vertical-plane feature unexplained — generate children
by combining hypotheses with the frame's simple hypotheses (II-F); compute the likelihood
of eq. 4 for each and update the posteriors recursively (II-G); merge duplicates (their
probabilities add), prune the improbable and cap the set, so a frame's cost does not grow
with the length of the sequence.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from psmscene.config import Config
from psmscene.frames import PointSetFeature, VerticalPlaneFeature
from psmscene.psm.explain import prepare_features
from psmscene.psm.freespace import FreeSpaceProfile
from psmscene.psm.generate import (
    IdSource,
    combine,
    repair_violations,
    simple_hypotheses,
    wall_candidates,
)
from psmscene.psm.likelihood import LikelihoodTerms, bayes_update, likelihood
from psmscene.psm.model import PSMHypothesis
from psmscene.psm.refine import refine_hypothesis
from psmscene.psm.visibility import visible_walls


@dataclass(slots=True)
class FilterStep:
    """What the filter did in one frame."""

    map_hypothesis: PSMHypothesis
    map_terms: LikelihoodTerms | None  # None when the frame carried no evidence
    posterior: float  # posterior probability of the MAP hypothesis
    hypotheses: int  # size of the set after the update
    generated: int = 0  # children and simple hypotheses added this frame
    repaired: int = 0  # hypotheses replaced by their repaired child
    visible: list[int] = field(default_factory=list)  # MAP walls visible in this frame


def _empty_hypothesis(ids: IdSource, frame_index: int) -> PSMHypothesis:
    return PSMHypothesis(ids.hypothesis(), [], 0.0, None, frame_index)


class HypothesisFilter:
    """The recursive Bayesian filter over PSM hypotheses (paper II-G)."""

    def __init__(self, cfg: Config) -> None:
        self.cfg = cfg
        self.ids = IdSource()
        self.hypotheses: list[PSMHypothesis] = []
        self.last_generation = -(10**9)
        self.map: PSMHypothesis = _empty_hypothesis(self.ids, 0)
        self._wanted = False  # the last frame asked for generation (a long feature unexplained)

    # ------------------------------------------------------------------ helpers
    def _visible(self, h: PSMHypothesis, camera_xy: np.ndarray, heading: float, fov: float):
        v = self.cfg.visibility
        return visible_walls(h, camera_xy, heading, fov, v.max_range, v.n_rays)

    def _dedupe(self) -> None:
        """Merge hypotheses with equal signatures: one survives with the summed probability."""
        best: dict[tuple, PSMHypothesis] = {}
        for h in self.hypotheses:
            sig = h.signature()
            kept = best.get(sig)
            if kept is None:
                best[sig] = h
            else:
                hi, lo = (kept, h) if kept.log_posterior >= h.log_posterior else (h, kept)
                hi.log_posterior = float(np.logaddexp(hi.log_posterior, lo.log_posterior))
                best[sig] = hi
        self.hypotheses = list(best.values())

    def _normalise(self) -> None:
        if not self.hypotheses:
            return
        lp = np.array([h.log_posterior for h in self.hypotheses])
        finite = np.isfinite(lp)
        if not finite.any():
            lp[:] = 0.0
        top = float(lp[finite].max()) if finite.any() else 0.0
        norm = top + math.log(float(np.exp(lp[finite] - top).sum())) if finite.any() else 0.0
        for h, v in zip(self.hypotheses, lp, strict=True):
            h.log_posterior = float(v - norm)

    def _prune_and_cap(self) -> None:
        g = self.cfg.hypotheses
        self.hypotheses = [h for h in self.hypotheses if math.isfinite(h.log_posterior)]
        if not self.hypotheses:
            return
        self.hypotheses.sort(key=lambda h: -h.log_posterior)
        top = self.hypotheses[0].log_posterior
        floor = top + math.log(g.prune_ratio)
        self.hypotheses = [h for h in self.hypotheses if h.log_posterior >= floor]
        del self.hypotheses[g.max_hypotheses :]
        self._normalise()

    # ------------------------------------------------------------------ one frame
    def step(
        self,
        frame_index: int,
        vertical: list[VerticalPlaneFeature],
        point_sets: list[PointSetFeature],
        profile: FreeSpaceProfile,
        heading: float,
        fov: float,
    ) -> FilterStep:
        """Refine, repair, generate and test the hypotheses with one frame's features."""
        cfg = self.cfg
        g = cfg.hypotheses
        cam = profile.origin
        generated = repaired = 0

        # II-E: refinement of every hypothesis with the frame's vertical-plane features
        # (association gates which walls a feature can update: walls out of view get none)
        for h in self.hypotheses:
            refine_hypothesis(h, vertical, h.wall_ids(), profile, cfg)

        # physical validity: repair hypotheses that hide what the camera observed
        survivors: list[PSMHypothesis] = []
        for h in self.hypotheses:
            child = repair_violations(h, profile, self.ids, frame_index, cfg)
            if child is None:
                survivors.append(h)
            else:
                repaired += 1
                survivors.append(child)
        self.hypotheses = survivors

        # II-F: generation
        candidates = wall_candidates(vertical, cfg)
        need = not self.hypotheses or all(not h.walls for h in self.hypotheses)
        due = frame_index - self.last_generation >= g.children_every
        wanted = self._wanted and frame_index - self.last_generation >= g.need_cooldown
        if candidates and (need or due or wanted):
            simple = simple_hypotheses(candidates, profile, self.ids, frame_index, cfg)
            if need:
                self.hypotheses = [h for h in self.hypotheses if h.walls] + simple
                generated += len(simple)
            else:
                parents = sorted(self.hypotheses, key=lambda h: -h.log_posterior)[: g.max_parents]
                children: list[PSMHypothesis] = []
                for p in parents:
                    for s in simple:
                        c = combine(p, s, profile, self.ids, frame_index, cfg)
                        if c is not None:
                            children.append(c)
                self.hypotheses.extend(children)
                generated += len(children)
            self.last_generation = frame_index
            self._dedupe()
            self._normalise()

        # II-G: test
        capped = np.array(
            [
                g.physical_priors and f.is_capped(g.cap_margin, cfg.features.max_height)
                for f in vertical
            ],
            dtype=bool,
        )
        prepared = prepare_features(vertical, point_sets, cfg.likelihood, capped)
        has_evidence = bool(vertical or point_sets)
        terms: list[LikelihoodTerms] = []
        by_id: dict[int, tuple[LikelihoodTerms, list[int]]] = {}
        if self.hypotheses and has_evidence:
            for h in self.hypotheses:
                vis = self._visible(h, cam, heading, fov)
                terms.append(likelihood(h, prepared, vis.count, cfg.likelihood))
                by_id[h.id] = (terms[-1], vis.wall_ids)
            prior = np.array([h.log_posterior for h in self.hypotheses])
            update = bayes_update(prior, np.array([t.value for t in terms]))
            for h, lp in zip(self.hypotheses, update.log_posterior, strict=True):
                h.log_posterior = float(lp)
        self._dedupe()
        self._prune_and_cap()

        if self.hypotheses:
            self.map = self.hypotheses[0]
        else:
            self.map = _empty_hypothesis(self.ids, frame_index)
        known = by_id.get(self.map.id)
        if known is not None:
            map_terms, visible_ids = known
        else:
            vis = self._visible(self.map, cam, heading, fov)
            visible_ids = vis.wall_ids
            map_terms = (
                likelihood(self.map, prepared, vis.count, cfg.likelihood) if has_evidence else None
            )
        # generation is wanted at once (II-F, "whenever needed") when the MAP leaves a long
        # vertical-plane feature that could be a wall unexplained
        self._wanted = bool(
            map_terms is not None
            and any(
                f.length >= g.need_feature_length and not cap and not ok
                for f, cap, ok in zip(
                    vertical, capped, map_terms.explanation.v_explained, strict=True
                )
            )
        )
        posterior = math.exp(self.map.log_posterior) if self.hypotheses else 0.0
        return FilterStep(
            self.map, map_terms, posterior, len(self.hypotheses), generated, repaired, visible_ids
        )
