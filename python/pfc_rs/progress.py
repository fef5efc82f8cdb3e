"""A small progress bar with rate and ETA on stderr; silent when not a terminal."""

from __future__ import annotations

import sys
import time


class Progress:
    """``with Progress(total, "grasps") as bar: bar.update(k)``.

    Draws at most ~10 times a second; ``quiet=None`` means quiet unless stderr is a TTY.
    """

    def __init__(self, total: int, unit: str = "it", quiet: bool | None = None, stream=None):
        self.total = max(int(total), 0)
        self.unit = unit
        self.stream = stream or sys.stderr
        self.quiet = (not self.stream.isatty()) if quiet is None else quiet
        self.done = 0
        self.start = time.perf_counter()
        self._last = 0.0

    def __enter__(self) -> Progress:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def update(self, n: int = 1) -> None:
        self.done += n
        now = time.perf_counter()
        if not self.quiet and (now - self._last > 0.1 or self.done >= self.total):
            self._last = now
            self._draw(now)

    def _draw(self, now: float) -> None:
        elapsed = now - self.start
        rate = self.done / elapsed if elapsed > 0 else 0.0
        frac = self.done / self.total if self.total else 1.0
        eta = (self.total - self.done) / rate if rate > 0 else float("inf")
        width = 28
        bar = "#" * int(frac * width) + "-" * (width - int(frac * width))
        eta_s = f"{eta:5.0f}s" if eta != float("inf") else "    ?s"
        self.stream.write(f"\r[{bar}] {self.done}/{self.total} {self.unit} {rate:8.1f}/s ETA {eta_s}")
        self.stream.flush()

    def close(self) -> None:
        if not self.quiet:
            self._draw(time.perf_counter())
            self.stream.write("\n")
            self.stream.flush()
