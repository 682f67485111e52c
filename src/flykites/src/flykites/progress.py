"""A one-line progress bar on stderr for batch commands (compare, soak)."""

import sys
import time


class ProgressBar:
    """``[#####-----] done/total, failures, elapsed`` on one stderr line."""

    def __init__(self, total: int, enabled: bool = True, width: int = 28, label: str = "compare") -> None:
        self.label = label
        self.total = max(0, total)
        self.enabled = enabled and sys.stderr is not None
        self.width = width
        self.done = 0
        self.failed = 0
        self.t0 = time.perf_counter()
        self.draw()

    def step(self, failed: bool = False) -> None:
        self.done += 1
        self.failed += int(failed)
        self.draw()

    def note(self, line: str) -> None:
        """Print ``line`` above the bar (e.g. a failed run as it happens)."""
        if self.enabled:
            sys.stderr.write("\r" + line + " " * max(0, len(self.text()) - len(line)) + "\n")
            self.draw()

    def text(self) -> str:
        frac = self.done / self.total if self.total else 1.0
        filled = int(round(frac * self.width))
        elapsed = time.perf_counter() - self.t0
        return (f"{self.label} [{'#' * filled}{'-' * (self.width - filled)}] {self.done}/{self.total} runs, "
                f"{self.failed} failed, {elapsed:6.1f} s")

    def draw(self) -> None:
        if self.enabled:
            sys.stderr.write("\r" + self.text())
            sys.stderr.flush()

    def close(self) -> None:
        if self.enabled:
            sys.stderr.write("\n")
            sys.stderr.flush()
