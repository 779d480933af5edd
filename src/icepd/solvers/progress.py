"""Progress display (tqdm), silent when asked or when nothing is attached."""

from __future__ import annotations

import sys

from tqdm.auto import tqdm


def progress_bar(total: int, desc: str, quiet: bool):
    """A tqdm bar on stderr with ETA; disabled with ``quiet``."""
    return tqdm(
        total=total,
        desc=desc,
        unit="step",
        disable=quiet,
        file=sys.stderr,
        mininterval=0.5,
        dynamic_ncols=True,
        leave=False,
    )
