"""Progress on the terminal for long work: a bar with an ETA, and a status line."""
from __future__ import annotations

import sys
import time
from typing import Callable, TextIO


class Progress:
    """A one-line progress bar on stderr with an ETA; silent when stderr is not a terminal
    unless force=True (then it prints a line every ~10 %)."""

    def __init__(self, total: int, label: str = "", force: bool = False, stream: TextIO | None = None) -> None:
        self.total, self.label = max(1, int(total)), label
        self.stream = stream or sys.stderr
        self.tty = getattr(self.stream, "isatty", lambda: False)()
        self.force = force
        self.t0 = time.perf_counter()
        self.last_decile = -1

    def update(self, done: int, note: str = "") -> None:
        frac = min(1.0, done / self.total)
        el = time.perf_counter() - self.t0
        eta = el / frac - el if frac > 0 else float("nan")
        if self.tty:
            bar = "#" * int(30 * frac) + "-" * (30 - int(30 * frac))
            self.stream.write(f"\r{self.label} [{bar}] {100 * frac:5.1f}%  ETA {eta:6.1f} s  {note}   ")
            self.stream.flush()
        elif self.force and int(10 * frac) != self.last_decile:
            self.last_decile = int(10 * frac)
            self.stream.write(f"{self.label} {100 * frac:5.1f}%  ETA {eta:6.1f} s  {note}\n")
            self.stream.flush()

    def close(self) -> None:
        if self.tty:
            self.stream.write("\n")
            self.stream.flush()


class StatusLine:
    """One progress line for long work whose length is not known in steps: status(stage,
    fraction or None, note) redraws it on a terminal (at most `every` s apart, with an ETA for the
    stage when a fraction is given); where stderr is not a terminal, it prints a line when the
    stage changes and then at most every `plain_every` s. close() ends the line."""

    def __init__(self, label: str, stream: TextIO | None = None, every: float = 0.5, plain_every: float = 30.0,
                 clock: Callable[[], float] = time.monotonic) -> None:
        self.label, self.stream, self.clock = label, stream or sys.stderr, clock
        self.tty = getattr(self.stream, "isatty", lambda: False)()
        self.every, self.plain_every = every, plain_every
        self.stage, self.stage_t0, self.last, self.width = None, 0.0, -1e300, 0

    def eta(self, fraction: float | None, now: float) -> str:
        spent = now - self.stage_t0
        if fraction is None or not 0.0 < fraction < 1.0 or spent <= 0.0:  # at a stage's start: no rate yet
            return ""
        return f", ETA {spent / fraction - spent:.0f} s"

    def __call__(self, stage: str, fraction: float | None = None, note: str = "") -> None:
        now = self.clock()
        new = stage != self.stage
        if new:
            self.stage, self.stage_t0 = stage, now
        if not new and now - self.last < (self.every if self.tty else self.plain_every):
            return
        self.last = now
        pct = "" if fraction is None else f" {100 * min(max(fraction, 0.0), 1.0):3.0f}%"
        text = f"{self.label}: {stage}{pct}{self.eta(fraction, now)}: {note}"
        if self.tty:  # one line: cut to the terminal's width, or the carriage return would not reach its start
            import shutil
            text = text[:max(shutil.get_terminal_size().columns - 1, 20)]
            self.stream.write("\r" + text.ljust(self.width))
            self.width = len(text)
        else:
            self.stream.write(text + "\n")
        self.stream.flush()

    def close(self) -> None:
        if self.tty and self.width:
            self.stream.write("\n")
            self.stream.flush()
        self.width = 0
