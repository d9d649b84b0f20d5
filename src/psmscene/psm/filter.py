"""The on-line generate-and-test loop over a bounded set of PSM hypotheses (paper II-E-G).

Per frame: refine every hypothesis with the frame's vertical-plane features (II-E);
repair the ones that hide observed free space (openings, shorter or removed walls) and
drop the originals, which are physically impossible; every ``children_every`` frames — or
at once when the MAP leaves a long vertical-plane feature unexplained — generate children
by combining hypotheses with the frame's simple hypotheses (II-F); compute the likelihood
of eq. 4 for each and update the posteriors recursively (II-G); merge duplicates (their
probabilities add), prune the improbable and cap the set, so a frame's cost does not grow
with the length of the sequence.

:meth:`HypothesisFilter.step` runs these phases as methods (``_refine``, ``_repair``,
``_generate``, ``_score``, ``_prune``, ``_select``); the likelihood, the Bayesian update,
normalisation and pruning are the public functions of :mod:`psmscene.psm.likelihood`. The
filter reads its config sections through :class:`FilterParams` (built from a Config in one
place, :meth:`FilterParams.from_config`), and the floor seen so far is an argument of each
step, never attached to the frame's free-space profile.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from psmscene.config import (
    Config,
    FreeSpaceConfig,
    HypothesisConfig,
    LikelihoodConfig,
    VisibilityConfig,
)
from psmscene.frames import PointSetFeature, VerticalPlaneFeature
from psmscene.psm.explain import PreparedFeatures, prepare_features
from psmscene.psm.floormap import FloorMap
from psmscene.psm.freespace import FreeSpaceProfile
from psmscene.psm.generate import (
    IdSource,
    WallCandidate,
    combine,
    duplicate_key,
    observed_walls,
    repair_violations,
    simple_hypotheses,
    wall_candidates,
)
from psmscene.psm.likelihood import LikelihoodTerms, bayes_update, likelihood, normalise, prune
from psmscene.psm.model import PSMHypothesis, Wall
from psmscene.psm.refine import refine_hypothesis
from psmscene.psm.visibility import VisibleWalls, visible_walls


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


@dataclass(frozen=True, slots=True)
class FilterParams:
    """The config sections the filter reads (II-E-G), taken from a Config in one place."""

    hypotheses: HypothesisConfig
    visibility: VisibilityConfig
    freespace: FreeSpaceConfig
    likelihood: LikelihoodConfig
    max_height: float  # FeatureConfig.max_height: the map's height cap (capped planes)

    @staticmethod
    def from_config(cfg: Config) -> FilterParams:
        """The filter's sections of ``cfg``."""
        return FilterParams(
            cfg.hypotheses, cfg.visibility, cfg.freespace, cfg.likelihood, cfg.features.max_height
        )


@dataclass(slots=True)
class _Scores:
    """The test of one frame (II-G): its prepared features and each hypothesis' terms."""

    prepared: PreparedFeatures
    capped: np.ndarray  # (V,) bool: planes the camera sees above (no wall explains them)
    has_evidence: bool  # the frame has features
    by_id: dict[int, tuple[LikelihoodTerms, list[int]]]  # id -> (terms, visible wall ids)


def _empty_hypothesis(ids: IdSource, frame_index: int) -> PSMHypothesis:
    return PSMHypothesis(ids.hypothesis(), [], 0.0, None, frame_index)


class HypothesisFilter:
    """The recursive Bayesian filter over PSM hypotheses (paper II-G)."""

    def __init__(self, params: FilterParams) -> None:
        self.params = params
        self.ids = IdSource()
        self.clock = 0  # frame periods of the stream so far (FrameClock: lost frames count)
        self.restart(0)

    def restart(self, frame_index: int) -> None:
        """Forget the hypotheses: the next frame starts the set again, as the first frame
        did (a new view, :attr:`psmscene.perceive.Percept.new_view`; the constructor starts
        here too). Ids go on from where they were, so no id of the new view names a wall of
        the old one."""
        self.hypotheses: list[PSMHypothesis] = []
        self.last_generation = -(10**9)  # the clock at the last generation
        self._weight = 1.0  # this frame's weight in the Bayesian update (step)
        self.map: PSMHypothesis = _empty_hypothesis(self.ids, frame_index)
        self._wanted = False  # the last frame asked for generation (a long feature unexplained)

    @classmethod
    def from_config(cls, cfg: Config) -> HypothesisFilter:
        """A filter with the sections of ``cfg`` it reads (:meth:`FilterParams.from_config`)."""
        return cls(FilterParams.from_config(cfg))

    # ------------------------------------------------------------------ helpers
    def _visible(
        self, h: PSMHypothesis, camera_xy: np.ndarray, heading: float, fov: float
    ) -> VisibleWalls:
        v = self.params.visibility
        return visible_walls(h, camera_xy, heading, fov, v.max_range, v.n_rays)

    def _dedupe(self) -> None:
        """Merge hypotheses with equal signatures: one survives with the summed probability."""
        best: dict[tuple, PSMHypothesis] = {}
        for h in self.hypotheses:
            sig = duplicate_key(h, self.params.hypotheses)
            kept = best.get(sig)
            if kept is None:
                best[sig] = h
            else:
                hi, lo = (kept, h) if kept.log_posterior >= h.log_posterior else (h, kept)
                hi.log_posterior = float(np.logaddexp(hi.log_posterior, lo.log_posterior))
                best[sig] = hi
        self.hypotheses = list(best.values())

    def _new_children(self, children: list[PSMHypothesis]) -> list[PSMHypothesis]:
        """The children that are new: one per signature (the most probable), none that
        duplicates a hypothesis already in the set. A child starts with its parent's
        probability, so the same child made from several simple hypotheses (or a child equal
        to a hypothesis the set holds) must not add that probability up (II-G's merge of
        duplicates is for hypotheses that converge, not for copies)."""
        g = self.params.hypotheses
        held = {duplicate_key(h, g) for h in self.hypotheses}
        best: dict[tuple, PSMHypothesis] = {}
        for c in children:
            key = duplicate_key(c, g)
            if key in held:
                continue
            kept = best.get(key)
            if kept is None or c.log_posterior > kept.log_posterior:
                best[key] = c
        return list(best.values())

    def _normalise(self) -> None:
        """Posteriors of the set normalised (:func:`psmscene.psm.likelihood.normalise`)."""
        if not self.hypotheses:
            return
        lp = normalise(np.array([h.log_posterior for h in self.hypotheses]))
        for h, v in zip(self.hypotheses, lp, strict=True):
            h.log_posterior = float(v)

    # ------------------------------------------------------------------ the phases
    def _refine(self, vertical: list[VerticalPlaneFeature], profile: FreeSpaceProfile) -> None:
        """II-E: refine every hypothesis with the frame's vertical-plane features (association
        gates which walls a feature can update: walls out of view get none)."""
        p = self.params
        for h in self.hypotheses:
            refine_hypothesis(h, vertical, h.wall_ids(), profile, p.hypotheses, p.freespace)

    def _observed(self, candidates: list[WallCandidate], profile: FreeSpaceProfile) -> list[Wall]:
        """The planes this frame sees that could be walls (``hypotheses.stacked_on_seen``):
        a hypothesis's wall close in front of one of them is furniture (only those that
        could stand behind a wall of the set are made)."""
        g = self.params.hypotheses
        if not (g.physical_priors and g.stacked_on_seen) or not candidates:
            return []
        near = [w for h in self.hypotheses for w in h.walls]
        return observed_walls(candidates, profile, g, self.params.freespace, near)

    def _repair(
        self,
        profile: FreeSpaceProfile,
        floor: FloorMap | None,
        frame_index: int,
        behind: list[Wall] | None = None,
    ) -> int:
        """Physical validity (II-F): hypotheses that hide what the camera observed, or hold
        the face of furniture in front of a plane ``behind`` seen this frame, are replaced
        by their repaired child. Returns the number repaired."""
        p = self.params
        repaired = 0
        survivors: list[PSMHypothesis] = []
        for h in self.hypotheses:
            child = repair_violations(
                h, profile, floor, self.ids, frame_index, p.hypotheses, p.freespace, behind or ()
            )
            if child is None:
                survivors.append(h)
            else:
                repaired += 1
                survivors.append(child)
        self.hypotheses = survivors
        return repaired

    def _generate(
        self,
        frame_index: int,
        candidates: list[WallCandidate],
        profile: FreeSpaceProfile,
        floor: FloorMap | None,
        behind: list[Wall] | None = None,
    ) -> tuple[int, list[PSMHypothesis]]:
        """II-F: simple hypotheses when the set has no walls, else children of the most
        probable hypotheses, every ``children_every`` frames or when the last frame wanted
        them (``behind``: the planes seen this frame, :meth:`_observed`). Returns the number
        added and, when the set had no walls, the simple hypotheses (else [])."""
        p = self.params
        g = p.hypotheses
        need = not self.hypotheses or all(not h.walls for h in self.hypotheses)
        since = self.clock - self.last_generation  # frame periods, lost frames included
        due = since >= g.children_every
        wanted = self._wanted and since >= g.need_cooldown
        if not (candidates and (need or due or wanted)):
            return 0, []
        simple = simple_hypotheses(
            candidates, profile, floor, self.ids, frame_index, g, p.freespace, p.visibility
        )
        if need:
            self.hypotheses = [h for h in self.hypotheses if h.walls] + simple
            generated = len(simple)
        else:
            generated = self._add_children(simple, frame_index, profile, floor, behind)
        self.last_generation = self.clock
        self._dedupe()
        self._normalise()
        return generated, simple if need else []

    def _add_children(
        self,
        simple: list[PSMHypothesis],
        frame_index: int,
        profile: FreeSpaceProfile,
        floor: FloorMap | None,
        behind: list[Wall] | None = None,
    ) -> int:
        """II-F: children of the ``max_parents`` most probable hypotheses, each combined with
        each simple hypothesis (consistent also with the planes ``behind`` seen this frame);
        the new ones are added. Returns the number added."""
        p = self.params
        g = p.hypotheses
        parents = sorted(self.hypotheses, key=lambda h: -h.log_posterior)[: g.max_parents]
        children: list[PSMHypothesis] = []
        for parent in parents:
            for s in simple:
                c = combine(
                    parent,
                    s,
                    profile,
                    floor,
                    self.ids,
                    frame_index,
                    g,
                    p.freespace,
                    p.visibility,
                    behind or (),
                )
                if c is not None:
                    children.append(c)
        children = self._new_children(children)
        self.hypotheses.extend(children)
        return len(children)

    def _score(
        self,
        vertical: list[VerticalPlaneFeature],
        point_sets: list[PointSetFeature],
        cam: np.ndarray,
        heading: float,
        fov: float,
    ) -> _Scores:
        """II-G: the likelihood of every hypothesis and the recursive Bayesian update."""
        p = self.params
        g = p.hypotheses
        capped = np.array(
            [g.physical_priors and f.is_capped(g.cap_margin, p.max_height) for f in vertical],
            dtype=bool,
        )
        prepared = prepare_features(vertical, point_sets, p.likelihood, capped, cam)
        has_evidence = bool(vertical or point_sets)
        terms: list[LikelihoodTerms] = []
        by_id: dict[int, tuple[LikelihoodTerms, list[int]]] = {}
        if self.hypotheses and has_evidence:
            for h in self.hypotheses:
                vis = self._visible(h, cam, heading, fov)
                terms.append(likelihood(h, prepared, vis.count, p.likelihood))
                by_id[h.id] = (terms[-1], vis.wall_ids)
            prior = np.array([h.log_posterior for h in self.hypotheses])
            update = bayes_update(prior, np.array([t.value for t in terms]), self._weight)
            for h, lp in zip(self.hypotheses, update.log_posterior, strict=True):
                h.log_posterior = float(lp)
        return _Scores(prepared, capped, has_evidence, by_id)

    def _prune(self) -> None:
        """Merge duplicates, drop the improbable (:func:`psmscene.psm.likelihood.prune`),
        keep the ``max_hypotheses`` most probable (MAP first) and renormalise."""
        g = self.params.hypotheses
        self._dedupe()
        keep = prune(np.array([h.log_posterior for h in self.hypotheses]), g.prune_ratio)
        kept = [h for h, k in zip(self.hypotheses, keep, strict=True) if k]
        kept.sort(key=lambda h: -h.log_posterior)  # stable: ties keep their order
        self.hypotheses = kept[: g.max_hypotheses]
        self._normalise()

    def _select(
        self,
        frame_index: int,
        vertical: list[VerticalPlaneFeature],
        scores: _Scores,
        cam: np.ndarray,
        heading: float,
        fov: float,
    ) -> tuple[LikelihoodTerms | None, list[int]]:
        """The MAP hypothesis, its terms and visible walls; and whether the next frame should
        generate at once (II-F, "whenever needed": the MAP leaves a long vertical-plane
        feature that could be a wall unexplained)."""
        g = self.params.hypotheses
        self.map = (
            self.hypotheses[0] if self.hypotheses else _empty_hypothesis(self.ids, frame_index)
        )
        known = scores.by_id.get(self.map.id)
        if known is not None:
            map_terms, visible_ids = known
        else:
            vis = self._visible(self.map, cam, heading, fov)
            visible_ids = vis.wall_ids
            map_terms = (
                likelihood(self.map, scores.prepared, vis.count, self.params.likelihood)
                if scores.has_evidence
                else None
            )
        if map_terms is None:
            # a frame without features (no depth at all) says nothing about what the MAP
            # leaves unexplained: a generation the last frame asked for stays wanted
            return map_terms, visible_ids
        self._wanted = bool(
            any(
                f.length >= g.need_feature_length and not cap and not ok
                for f, cap, ok in zip(
                    vertical, scores.capped, map_terms.explanation.v_explained, strict=True
                )
            )
        )
        return map_terms, visible_ids

    # ------------------------------------------------------------------ one frame
    def step(
        self,
        frame_index: int,
        vertical: list[VerticalPlaneFeature],
        point_sets: list[PointSetFeature],
        profile: FreeSpaceProfile,
        floor: FloorMap | None,
        heading: float,
        fov: float,
        periods: int = 1,
    ) -> FilterStep:
        """Refine, repair, generate, test, prune and select with one frame's features (II-E-G).
        ``floor`` is the floor seen so far (all frames), None to not use it. ``periods`` is
        the number of frame periods of the stream since the last step
        (:class:`psmscene.frameclock.FrameClock`): frames lost or skipped before this one
        count towards ``children_every`` and ``need_cooldown``."""
        cam = profile.origin
        periods = max(int(periods), 1)
        self.clock += periods
        # the frame's evidence stands for the frames lost before it, up to gap_weight_max
        self._weight = float(min(periods, max(self.params.hypotheses.gap_weight_max, 1)))
        self._refine(vertical, profile)
        candidates = wall_candidates(vertical, self.params.hypotheses, self.params.max_height)
        observed = self._observed(candidates, profile)
        repaired = self._repair(profile, floor, frame_index, observed)
        generated, simple = self._generate(frame_index, candidates, profile, floor, observed)
        scores = self._score(vertical, point_sets, cam, heading, fov)
        if simple and self.params.hypotheses.first_children:
            # the set had no walls: the simple hypotheses alone hold at most three walls, so
            # their children (tested on the same frame) give the first frame's MAP all walls
            added = self._add_children(simple, frame_index, profile, floor, observed)
            if added:
                generated += added
                for h in self.hypotheses:
                    h.log_posterior = 0.0  # a fresh set: the prior is uniform
                self._dedupe()
                self._normalise()
                scores = self._score(vertical, point_sets, cam, heading, fov)
        self._prune()
        map_terms, visible_ids = self._select(frame_index, vertical, scores, cam, heading, fov)
        posterior = math.exp(self.map.log_posterior) if self.hypotheses else 0.0
        return FilterStep(
            self.map, map_terms, posterior, len(self.hypotheses), generated, repaired, visible_ids
        )
