"""Progress bars for long work, silenced by `quiet` (the CLI's `--quiet`)."""

from __future__ import annotations

from tqdm.auto import tqdm

__all__ = ["progress"]


def progress(iterable=None, *, total=None, desc: str = "", quiet: bool = False, unit: str = "it"):
    """A tqdm bar on stderr, or a silent pass-through when `quiet`."""
    return tqdm(iterable, total=total, desc=desc, disable=quiet, unit=unit, leave=False,
                dynamic_ncols=True)
