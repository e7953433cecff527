"""A small progress bar on stderr (stdout stays clean for --json)."""

from __future__ import annotations

import sys
import time


class Progress:
    """Callable ``progress(done, total)`` that draws a bar on stderr.

    On a terminal the bar is redrawn in place; otherwise a line is written
    at every 10 % so that logs stay short. ``enabled=False`` silences it.
    """

    def __init__(self, label: str, enabled: bool = True, stream=None) -> None:
        self.label = label
        self.enabled = enabled
        self.stream = sys.stderr if stream is None else stream
        try:
            self.tty = bool(getattr(self.stream, "isatty", lambda: False)())
        except (OSError, ValueError):
            self.tty = False
        self.t0 = time.perf_counter()
        self.last_decile = -1
        self.finished = False

    def __call__(self, done: int, total: int) -> None:
        if not self.enabled or total <= 0 or self.stream is None:
            return
        try:
            self._draw(done, total)
        except (OSError, ValueError):
            # stderr closed or a broken pipe: progress is dropped, the run goes on.
            self.enabled = False

    def _draw(self, done: int, total: int) -> None:
        frac = min(1.0, done / total)
        elapsed = time.perf_counter() - self.t0
        if self.tty:
            n = int(30 * frac)
            self.stream.write(f"\r{self.label} [{'#' * n}{'.' * (30 - n)}] {100 * frac:5.1f}% "
                              f"{elapsed:6.1f} s")
            if frac >= 1.0:
                self.stream.write("\n")
            self.stream.flush()
        else:
            decile = int(10 * frac)
            if decile > self.last_decile:
                self.last_decile = decile
                self.stream.write(f"{self.label}: {100 * frac:3.0f}% ({elapsed:.1f} s)\n")
                self.stream.flush()
