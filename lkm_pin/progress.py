"""A one-line text progress bar on stderr, for long tracking, sampling and sweeping runs."""

from __future__ import annotations

import sys
import time


def _duration(seconds: float) -> str:
    """h:mm:ss, or m:ss under an hour."""
    whole = round(seconds)
    hours, rest = divmod(whole, 3600)
    minutes, secs = divmod(rest, 60)
    return f"{hours}:{minutes:02d}:{secs:02d}" if hours else f"{minutes}:{secs:02d}"


class ProgressBar:
    """Call as bar(done, total); ends the line at the end.

    Without ``unit`` it redraws only when the bar grows. With ``unit`` (e.g.
    ``"sets"``) every call redraws, and the line also gives the rate and the
    time left, both from the items finished since the first call (items done
    before it, such as ones resumed from a file, count for neither).
    """

    def __init__(self, label: str, width: int = 40, unit: str | None = None) -> None:
        self.label, self.width, self.unit, self.shown = label, width, unit, -1
        self.first: tuple[int, float] | None = None
        self.open = False  # a line is shown and not ended

    def __call__(self, done: int, total: int) -> None:
        """Show that done of total are finished."""
        now = time.monotonic()
        if self.first is None:
            self.first = (done, now)
        filled = self.width * done // max(total, 1)
        if filled == self.shown and done != total and self.unit is None:
            return
        self.shown = filled
        bar = "#" * filled + "." * (self.width - filled)
        text = f"\r{self.label} [{bar}] {done}/{total}"
        if self.unit is not None:
            count, elapsed = done - self.first[0], now - self.first[1]
            if count > 0 and elapsed > 0:
                rate = count / elapsed
                text += f", {rate:.3g} {self.unit}/s, {_duration((total - done) / rate)} left"
            elif done < total:
                text += f", {self.unit}/s not known yet"
            text += "  "  # covers the end of a longer line before
        end = "\n" if done == total else ""
        print(text, end=end, file=sys.stderr, flush=True)
        self.open = not end

    def close(self) -> None:
        """End the line if the bar stopped short of the end (an error or interrupt follows)."""
        if self.open:
            print(file=sys.stderr, flush=True)
            self.open = False
