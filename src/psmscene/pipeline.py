"""The two-core pipelined mode: a second process perceives frame t+1 (decoding, ground, pose,
features: :class:`psmscene.perceive.Perception`) while this process interprets frame t
(hypotheses, clutter, labels: :meth:`Interpreter.interpret`) (paper Fig. 1).

Stage 1 of a frame depends only on the stage 1 of earlier frames, and stage 2 only on
stage 1's output, so splitting them gives results identical to the sequential run. A
process, not a thread, because most of stage 1 holds Python's global interpreter lock.
The frames are any iterable (an opened sequence, a generator, a camera driver): the child
is forked and iterates it, so it is never pickled. Where ``fork`` is not available the
frames are processed sequentially in this process (same results). The colour image is sent
back only for the frames ``keep_rgb`` names (overlays, video): stage 2 never reads it.
"""

from __future__ import annotations

import multiprocessing as mp
from collections.abc import Callable, Iterable, Iterator
from dataclasses import replace
from typing import Any

import numpy as np

from psmscene.config import Config
from psmscene.frames import Frame
from psmscene.interpret import FrameResult, Interpreter
from psmscene.perceive import Percept, Perception

_DONE = "done"


def _worker(
    frames: Iterable[Frame], cfg: Config, queue: Any, keep_rgb: Callable[[int], bool]
) -> None:  # pragma: no cover - runs in the child process
    try:
        perception = Perception(cfg)
        for frame in frames:
            p = perception.perceive(frame)
            if not keep_rgb(frame.index):
                p.frame = replace(p.frame, rgb=np.zeros((0, 0, 3), dtype=np.uint8), luma=None)
            queue.put(p)
        queue.put(_DONE)
    except BaseException as exc:  # report any failure to the parent, then stop
        queue.put(exc)


def run_pipelined(
    frames: Iterable[Frame],
    cfg: Config,
    labels: Callable[[int], bool],
    depth: int = 3,
    keep_rgb: Callable[[int], bool] = lambda _: False,
) -> tuple[Interpreter, Iterator[FrameResult]]:
    """The interpreter of stage 2 and an iterator over the results of ``frames``, stage 1
    computed in a forked second process; ``labels(index)`` says which frames get labels,
    ``keep_rgb(index)`` which send their colour image back (overlays, video)."""
    interp = Interpreter(cfg)
    if "fork" not in mp.get_all_start_methods():
        return interp, interp.run(frames, lambda f: labels(f.index))
    ctx = mp.get_context("fork")
    queue = ctx.Queue(maxsize=depth)
    proc = ctx.Process(target=_worker, args=(frames, cfg, queue, keep_rgb), daemon=True)

    def results() -> Iterator[FrameResult]:
        proc.start()
        try:
            while True:
                item = queue.get()
                if isinstance(item, str) and item == _DONE:
                    break
                if isinstance(item, BaseException):
                    raise item
                assert isinstance(item, Percept)
                yield interp.interpret(item, labels(item.frame.index))
        finally:
            if proc.is_alive():
                proc.terminate()
            proc.join(timeout=5)

    return interp, results()
