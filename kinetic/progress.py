"""A minimal progress bar over simulated time (tqdm when shown)."""

from __future__ import annotations

import sys


class _Progress:
    """Minimal progress bar over simulated time (tqdm when shown)."""

    def __init__(self, t0: float, t_end: float, show: bool):
        self.t0 = t0
        self.bar = None
        if show:
            from tqdm import tqdm
            self.bar = tqdm(total=t_end - t0, unit="t", file=sys.stderr,
                            bar_format="{l_bar}{bar}| {n:.3g}/{total:.3g} [{elapsed}<{remaining}]")

    def update(self, t: float) -> None:
        if self.bar is not None:
            self.bar.n = t - self.t0
            self.bar.refresh()

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()
