"""A one-line progress bar on stderr for long work; silent when stderr is not a terminal."""

from __future__ import annotations

import sys
import time
from typing import TextIO

__all__ = ["ProgressBar"]


class ProgressBar:
    """``label  7/20 [#######-------------]  text  12.3 s``, redrawn in place.

    Parameters
    ----------
    total : int
        Steps to the end.
    label : str
    enabled : bool, optional
        Default: whether ``stream`` is a terminal.
    stream : text file, optional
        Default ``sys.stderr``.
    width : int
        Characters of the bar itself.
    """

    def __init__(
        self,
        total: int,
        label: str = "",
        *,
        enabled: bool | None = None,
        stream: TextIO | None = None,
        width: int = 24,
    ) -> None:
        self.total = max(1, int(total))
        self.label = label
        self.stream = sys.stderr if stream is None else stream
        self.enabled = self.stream.isatty() if enabled is None else bool(enabled)
        self.width = int(width)
        self.done = 0
        self.text = ""
        self.started = time.perf_counter()

    def update(self, done: int, text: str = "") -> None:
        """Show ``done`` of ``total`` steps with ``text`` beside the bar.

        Parameters
        ----------
        done : int
        text : str
        """
        self.done = min(int(done), self.total)
        self.text = text
        if not self.enabled:
            return
        filled = round(self.width * self.done / self.total)
        bar = "#" * filled + "-" * (self.width - filled)
        elapsed = time.perf_counter() - self.started
        line = f"{self.label} {self.done:>{len(str(self.total))}}/{self.total} [{bar}] {text}"
        self.stream.write(f"\r{line}  {elapsed:6.1f} s\x1b[K")
        self.stream.flush()

    def close(self, text: str | None = None) -> None:
        """End the line, with ``text`` beside the bar (default: the last update's).

        Parameters
        ----------
        text : str, optional
        """
        if self.enabled:
            self.update(self.done, self.text if text is None else text)
            self.stream.write("\n")
            self.stream.flush()
