"""Progress bars for long work, silenced by `quiet` (the CLI's `--quiet`)."""

from __future__ import annotations

__all__ = ["progress"]


class _Silent:
    """What a quiet bar answers: nothing shown, and tqdm not even imported (a fifth of
    `import ncsbdd` went to `tqdm.auto` and the asyncio it pulls in)."""

    def __init__(self, iterable=None):
        self.iterable, self.n = iterable, 0

    def __iter__(self):
        return iter(self.iterable)

    def update(self, n: int = 1) -> None:
        self.n += n

    def close(self) -> None:
        pass

    def set_postfix(self, refresh: bool = True, **values) -> None:
        pass

    def __enter__(self):
        return self

    def __exit__(self, *exc) -> None:
        pass


def progress(iterable=None, *, total=None, desc: str = "", quiet: bool = False, unit: str = "it"):
    """A tqdm bar on stderr, or a silent pass-through when `quiet`."""
    if quiet:
        return _Silent(iterable)
    from tqdm.std import tqdm  # on first use: start-up stays lean (benchmarks/bench_startup.py)

    return tqdm(iterable, total=total, desc=desc, unit=unit, leave=False, dynamic_ncols=True)
