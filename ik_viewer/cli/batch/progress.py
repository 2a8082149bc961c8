"""A batch's progress on stderr: :class:`Progress`.

Files done, failed and skipped, frames per second and time left (reckoned from the input bytes still to
read at the rate so far). On a terminal, a tqdm bar redrawn in place (at most 10 times a second), which lines
printed meanwhile (an error, a file's summary) do not break; otherwise a line each time another 10 % of the
files is through. tqdm is imported only for a terminal.
"""

from __future__ import annotations

import functools
import math
import time
from dataclasses import dataclass, field
from typing import Any, TextIO

BAR_WIDTH = 20
"""The bar's characters between its brackets."""


def _clock(seconds: float) -> str:
    s = int(round(seconds))
    h, rest = divmod(s, 3600)
    return f"{h}:{rest // 60:02d}:{rest % 60:02d}" if h else f"{rest // 60}:{rest % 60:02d}"


@dataclass
class Progress:
    """Files done, failed and skipped, frames per second and time left, on ``stream`` (see the module's text)."""

    command: str
    total: int
    total_bytes: int
    stream: TextIO
    tty: bool
    done: int = 0
    failed: int = 0
    skipped: int = 0
    frames: int = 0
    read_bytes: int = 0
    started: float = field(default_factory=time.perf_counter)
    _tenths: int = 0
    _bar: Any = None  # the tqdm bar, once a file is through on a terminal

    @property
    def through(self) -> int:
        """The files done, failed or skipped so far."""
        return self.done + self.failed + self.skipped

    def add(self, status: str, frames: int = 0, nbytes: int = 0) -> None:
        """One more file through."""
        if status == "done":
            self.done += 1
        elif status == "skipped":
            self.skipped += 1
        else:
            self.failed += 1
        if status != "skipped":
            self.frames += frames
            self.read_bytes += nbytes
        if self.tty:
            self._tick()
            return
        tenths = math.floor(10 * self.through / self.total) if self.total else 10
        if tenths > self._tenths:
            self._tenths = tenths
            print(self.line(), file=self.stream, flush=True)

    def status(self) -> str:
        """The progress without the command's name: ``52% 1350/2605 files (...), 4,100 frames/s, 5:20 left``."""
        through = self.through
        pct = 100.0 * through / self.total if self.total else 100.0
        elapsed = time.perf_counter() - self.started
        rate = self.frames / elapsed if elapsed > 0 else 0.0
        text = (
            f"{pct:3.0f}% {through}/{self.total} files "
            f"({self.done} done, {self.failed} failed, {self.skipped} skipped), {rate:,.0f} frames/s"
        )
        left = self.total_bytes - self.read_bytes
        if through < self.total and self.read_bytes > 0 and left > 0:
            text += f", {_clock(elapsed * left / self.read_bytes)} left"
        elif through < self.total:
            text += ", time left unknown"
        else:
            text += f", {_clock(elapsed)}"
        return text

    def line(self) -> str:
        """The progress as one line."""
        return f"{self.command}: {self.status()}"

    def say(self, text: str, stream: TextIO | None = None) -> None:
        """Print a line on ``stream`` (default: the progress's own) without breaking the bar."""
        out = stream if stream is not None else self.stream
        if self._bar is not None:
            self._bar.write(text, file=out)
            out.flush()
        else:
            print(text, file=out, flush=True)

    def close(self) -> None:
        """Draw the bar a last time and end its line."""
        if self._bar is not None:
            self._bar.close()
            self._bar = None

    def _tick(self) -> None:
        if self._bar is None:
            self._bar = _bar_type()(self, total=self.total, initial=self.through)
        else:
            self._bar.update(1)


@functools.cache
def _bar_type() -> type[Any]:
    """The tqdm bar of a :class:`Progress`: tqdm draws it (the bar, its redraws, the terminal's width, lines
    printed around it), :meth:`Progress.status` gives its text."""
    from tqdm import tqdm

    class Bar(tqdm):
        monitor_interval = 0  # no monitor thread (a pool's processes are forked after the bar is made)

        def __init__(self, progress: Progress, **kwargs: Any) -> None:
            self.progress = progress
            super().__init__(
                file=progress.stream,
                desc=progress.command,
                bar_format=f"{{desc}}: [{{bar:{BAR_WIDTH}}}] {{status}}",
                ascii="-#",
                dynamic_ncols=True,
                mininterval=0.1,
                **kwargs,
            )

        @property
        def format_dict(self) -> dict[str, Any]:
            return {**super().format_dict, "status": self.progress.status()}

    return Bar
