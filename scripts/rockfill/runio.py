"""Run outputs: atomic file writes, the run manifest (parameters, seed, code version) and a
terminal progress bar. Kept out of the C++ core."""
import json
import os
import subprocess
import sys
import time

from . import __version__, repoRoot
from .atomic import atomic_write_bytes, atomic_write_text  # noqa: F401 (re-exported)


def atomic_savefig(fig, path, **kw):
    import io
    buf = io.BytesIO()
    fig.savefig(buf, format=os.path.splitext(path)[1][1:] or "png", **kw)
    atomic_write_bytes(path, buf.getvalue())


def code_version():
    """rockfill version plus the git commit of the checkout (and '+dirty' if modified)."""
    try:
        root = repoRoot()
        rev = subprocess.run(["git", "-C", root, "rev-parse", "--short=12", "HEAD"], capture_output=True,
                             text=True, timeout=10).stdout.strip()
        dirty = subprocess.run(["git", "-C", root, "status", "--porcelain", "--untracked-files=no"],
                               capture_output=True, text=True, timeout=10).stdout.strip()
        if rev:
            return f"{__version__}+g{rev}" + ("-dirty" if dirty else "")
    except (OSError, subprocess.SubprocessError):
        pass
    return __version__


# What decides a run's numbers: the engine (C++ and its build) and the Python package that sets
# up and drives the runs. The diagnosis library and the docs only request or read runs.
ENGINE_SOURCES = ("CMakeLists.txt", "pkg", "scripts/rockfill")
NOT_ENGINE = ("scripts/rockfill/diagnosis",)


def engine_version(root=None):
    """rockfill version plus a hash of the contents of ENGINE_SOURCES (less NOT_ENGINE): the code
    part of a cached run's key. Unlike code_version() it does not change with a commit that
    touches only docs, tests or the diagnosis, so those do not throw the cached runs away; the
    run's manifest still records code_version()."""
    import hashlib
    root, h = root or repoRoot(), hashlib.sha256()
    skip = tuple(os.path.join(root, d) for d in NOT_ENGINE)
    for top in ENGINE_SOURCES:
        path = os.path.join(root, top)
        files = [path] if os.path.isfile(path) else sorted(
            os.path.join(d, f) for d, dirs, fs in os.walk(path) if not d.startswith(skip) and "__pycache__" not in d
            for f in fs if f.endswith((".py", ".cpp", ".hpp", ".h", ".txt", ".cmake")))
        for f in files:
            h.update(os.path.relpath(f, root).encode() + b"\0")
            with open(f, "rb") as fh:
                h.update(fh.read() + b"\0")
    return f"{__version__}+e{h.hexdigest()[:12]}"


def write_manifest(outdir, params, seed, extra=None):
    m = {"code_version": code_version(), "seed": seed, "parameters": params,
         "created_utc": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
         "python": sys.version.split()[0]}
    if extra:
        m.update(extra)
    atomic_write_text(os.path.join(outdir, "manifest.json"), json.dumps(m, indent=2, sort_keys=True) + "\n")
    return m


class Progress:
    """A one-line progress bar on stderr with an ETA; silent when stderr is not a terminal
    unless force=True (then it prints a line every ~10 %)."""

    def __init__(self, total, label="", force=False, stream=None):
        self.total, self.label = max(1, int(total)), label
        self.stream = stream or sys.stderr
        self.tty = getattr(self.stream, "isatty", lambda: False)()
        self.force = force
        self.t0 = time.perf_counter()
        self.last_decile = -1

    def update(self, done, note=""):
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

    def close(self):
        if self.tty:
            self.stream.write("\n")
            self.stream.flush()


class StatusLine:
    """One progress line for long work whose length is not known in steps: status(stage,
    fraction or None, note) redraws it on a terminal (at most `every` s apart, with an ETA for the
    stage when a fraction is given); where stderr is not a terminal, it prints a line when the
    stage changes and then at most every `plain_every` s. close() ends the line."""

    def __init__(self, label, stream=None, every=0.5, plain_every=30.0, clock=time.monotonic):
        self.label, self.stream, self.clock = label, stream or sys.stderr, clock
        self.tty = getattr(self.stream, "isatty", lambda: False)()
        self.every, self.plain_every = every, plain_every
        self.stage, self.stage_t0, self.last, self.width = None, 0.0, -1e300, 0

    def eta(self, fraction, now):
        spent = now - self.stage_t0
        if fraction is None or not 0.0 < fraction < 1.0 or spent <= 0.0:  # at a stage's start: no rate yet
            return ""
        return f", ETA {spent / fraction - spent:.0f} s"

    def __call__(self, stage, fraction=None, note=""):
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

    def close(self):
        if self.tty and self.width:
            self.stream.write("\n")
            self.stream.flush()
        self.width = 0
