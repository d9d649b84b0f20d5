"""Progress bars of the CLI (tqdm): on stderr, and only when stderr is a terminal (never in
logs, pipes or CI); ``--quiet`` turns them off too. tqdm is imported only when a bar is
shown (a run in a pipe or a log does not pay for the import)."""

from __future__ import annotations

import sys
from typing import Any


class NullBar:
    """What :func:`progress_bar` returns when no bar is shown: tqdm's calls, doing nothing
    (``n`` and ``total`` are kept, as callers read them)."""

    def __init__(self, total: int) -> None:
        self.total = total
        self.n = 0

    def update(self, n: int = 1) -> None:
        self.n += n

    def set_postfix_str(self, s: str = "", refresh: bool = True) -> None:
        pass

    def close(self) -> None:
        pass

    def __enter__(self) -> NullBar:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def progress_bar(total: int, desc: str, quiet: bool = False, unit: str = "frame") -> Any:
    """A tqdm bar over ``total`` items; a :class:`NullBar` when ``quiet`` or stderr is not a
    tty."""
    if quiet or not sys.stderr.isatty():
        return NullBar(total)
    from tqdm import tqdm

    return tqdm(
        total=total,
        desc=desc,
        unit=unit,
        file=sys.stderr,
        dynamic_ncols=True,
        mininterval=0.2,
        leave=True,
    )
