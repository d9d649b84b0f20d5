"""Wall ids as the outputs show them: label 100 + k and interpretation.json ``"id": k``.

Inside a run wall ids only grow (:class:`psmscene.psm.generate.IdSource` never recycles one:
corner links and duplicate detection key on them), but the outputs have room for
``0 <= k < MAX_WALL_ID`` (CONTRACT.md section 2). :class:`WallLabelIds` maps one onto the
other, stably for the whole run:

* a wall whose id is below ``MAX_WALL_ID`` keeps it (about 0.3 ids a frame are used: over
  two hours at 30 frames per second);
* past that, a wall gets the lowest k that no output has used and that no live wall holds.
  Such a k belongs to a wall that has left every hypothesis; since ids are never recycled
  that wall cannot come back, so k is free for good.
"""

from __future__ import annotations

from collections.abc import Iterable

from psmscene.frames import MAX_WALL_ID
from psmscene.psm.model import PSMHypothesis


class WallLabelIds:
    """Stable output ids of the walls of a run (see the module docstring)."""

    def __init__(self, limit: int = MAX_WALL_ID) -> None:
        self.limit = limit
        self.assigned: dict[int, int] = {}  # wall id -> output id
        self.used: set[int] = set()  # output ids handed out
        self._scan = 0  # every k below this is used or was live when passed

    def get(self, wall_id: int, live: Iterable[int]) -> int:
        """The output id of ``wall_id``; ``live`` are the ids of every wall in any hypothesis
        now (they may still appear in an output later)."""
        k = self.assigned.get(wall_id)
        if k is not None:
            return k
        if wall_id < self.limit:
            k = wall_id
        else:
            alive = set(live)
            while self._scan < self.limit and (self._scan in self.used or self._scan in alive):
                self._scan += 1
            if self._scan >= self.limit:
                raise RuntimeError(f"more than {self.limit} distinct walls in the outputs")
            k = self._scan
        self.assigned[wall_id] = k
        self.used.add(k)
        return k

    def of_model(self, h: PSMHypothesis, live: Iterable[int]) -> dict[int, int]:
        """Output ids of the walls of ``h`` and of their corner partners."""
        alive = list(live)
        ids = [w.id for w in h.walls]
        ids += [e.partner for w in h.walls for s in w.segments for e in (s.start, s.end)
                if e.partner is not None]  # fmt: skip
        return {w: self.get(w, alive) for w in ids}


def relabelled(h: PSMHypothesis, ids: dict[int, int]) -> PSMHypothesis:
    """A copy of ``h`` whose walls (and corner partners) carry their output ids."""
    out = h.copy()
    for w in out.walls:
        w.id = ids[w.id]
        for s in w.segments:
            for e in (s.start, s.end):
                if e.partner is not None:
                    e.partner = ids[e.partner]
    return out
