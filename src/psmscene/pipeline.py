"""The two-core pipelined mode: a second process reads and perceives frame t+1 (decoding,
ground, pose, features: :meth:`Interpreter.perceive`) while this process interprets frame t
(hypotheses, clutter, labels: :meth:`Interpreter.interpret`).

Stage 1 of a frame depends only on the stage 1 of earlier frames, and stage 2 only on
stage 1's output, so splitting them gives results identical to the sequential run. A
process, not a thread, because most of stage 1 holds Python's global interpreter lock.
The colour image is not sent back: stage 2 never reads it.
"""

from __future__ import annotations

import multiprocessing as mp
from collections.abc import Callable, Iterator
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np

from psmscene.config import Config
from psmscene.interpret import FrameResult, Interpreter, Percept

_DONE = "done"


def _worker(
    seq_path: Path, camera: Any, cfg: Config, total: int, queue: Any, seed: int
) -> None:  # pragma: no cover - runs in the child process
    from psmscene.io.sequence import open_sequence

    try:
        seq = open_sequence(seq_path, camera=camera)
        interp = Interpreter(cfg, seed=seed)
        for frame in seq:
            if frame.index >= total:
                break
            p = interp.perceive(frame)
            p.frame = replace(p.frame, rgb=np.zeros((0, 0, 3), dtype=np.uint8))
            queue.put(p)
        queue.put(_DONE)
    except BaseException as exc:  # report any failure to the parent, then stop
        queue.put(exc)


def run_pipelined(
    seq_path: Path,
    cfg: Config,
    total: int,
    labels: Callable[[int], bool],
    camera: Any = None,
    seed: int = 0,
    depth: int = 3,
) -> tuple[Interpreter, Iterator[FrameResult]]:
    """The interpreter of stage 2 and an iterator over the results of the frames of
    ``seq_path`` up to ``total``, computed with a second process for stage 1."""
    interp = Interpreter(cfg, seed=seed)
    ctx = mp.get_context("fork") if "fork" in mp.get_all_start_methods() else mp.get_context()
    queue = ctx.Queue(maxsize=depth)
    proc = ctx.Process(
        target=_worker, args=(Path(seq_path), camera, cfg, total, queue, seed), daemon=True
    )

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
