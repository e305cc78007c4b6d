"""The robot's progress line on a terminal: distance left, speed, what it is doing.

On a TTY one line is rewritten in place (at most ``LIVE_HZ`` times a second); into a
file or a pipe a line is written every ``LOG_INTERVAL_S`` seconds of wall-clock time,
so a log stays readable. ``close`` ends the live line.
"""

from __future__ import annotations

import time
from typing import TextIO

from wayplan_sim.mission import Progress

LIVE_HZ = 10.0
LOG_INTERVAL_S = 1.0


def progress_text(mode: str, progress: Progress) -> str:
    return (
        f"{mode}  t {progress.t:6.1f} s  {progress.distance_left:7.2f} m to go  "
        f"{progress.speed:5.2f} m/s  {progress.mode}"
    )


class ProgressLine:
    def __init__(self, out: TextIO, mode: str, *, live: bool | None = None) -> None:
        self.out = out
        self.mode = mode
        self.live = out.isatty() if live is None else live
        self._interval = 1.0 / LIVE_HZ if self.live else LOG_INTERVAL_S
        self._next = 0.0
        self._width = 0

    def __call__(self, progress: Progress) -> None:
        now = time.monotonic()
        if now < self._next:
            return
        self._next = now + self._interval
        text = progress_text(self.mode, progress)
        if self.live:
            # Pad over what a longer previous line left on screen.
            self.out.write("\r" + text.ljust(self._width))
            self._width = len(text)
        else:
            self.out.write(text + "\n")
        self.out.flush()

    def close(self) -> None:
        if self.live and self._width:
            self.out.write("\n")
            self.out.flush()
