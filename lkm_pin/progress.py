"""A one-line text progress bar on stderr, for long tracking and sampling runs."""

from __future__ import annotations

import sys


class ProgressBar:
    """Call as bar(done, total); redraws only when the bar grows, ends the line at the end."""

    def __init__(self, label: str, width: int = 40) -> None:
        self.label, self.width, self.shown = label, width, -1

    def __call__(self, done: int, total: int) -> None:
        """Show that done of total are finished."""
        filled = self.width * done // max(total, 1)
        if filled != self.shown or done == total:
            self.shown = filled
            bar = "#" * filled + "." * (self.width - filled)
            end = "\n" if done == total else ""
            print(f"\r{self.label} [{bar}] {done}/{total}", end=end, file=sys.stderr, flush=True)
