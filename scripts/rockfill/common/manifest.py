"""The run manifest (parameters, seed, code version) and the version keys of cached runs."""
from __future__ import annotations

import json
import os
import subprocess
import sys
import time
from typing import Any

from rockfill import __version__, repoRoot
from rockfill.common.atomic import atomic_write_text


def code_version() -> str:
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
# up and drives the runs. The diagnosis library only requests or reads runs, and the plots and
# pages only show them.
ENGINE_SOURCES = ("CMakeLists.txt", "pkg", "scripts/rockfill")
NOT_ENGINE = ("scripts/rockfill/diagnosis", "scripts/rockfill/common/plots.py", "scripts/rockfill/common/html_page.py",
              "scripts/rockfill/protocol/run_page.py", "scripts/rockfill/study/study_page.py")


def engine_version(root: str | None = None) -> str:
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
            os.path.join(d, f) for d, dirs, fs in os.walk(path) if "__pycache__" not in d
            for f in fs if f.endswith((".py", ".cpp", ".hpp", ".h", ".txt", ".cmake"))
            and not os.path.join(d, f).startswith(skip))
        for f in files:
            h.update(os.path.relpath(f, root).encode() + b"\0")
            with open(f, "rb") as fh:
                h.update(fh.read() + b"\0")
    return f"{__version__}+e{h.hexdigest()[:12]}"


def write_manifest(outdir: str, params: Any, seed: Any, extra: dict | None = None) -> dict:
    """Write outdir/manifest.json (code version, seed, parameters, time, Python, and `extra`); returns it."""
    m = {"code_version": code_version(), "seed": seed, "parameters": params,
         "created_utc": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
         "python": sys.version.split()[0]}
    if extra:
        m.update(extra)
    atomic_write_text(os.path.join(outdir, "manifest.json"), json.dumps(m, indent=2, sort_keys=True) + "\n")
    return m
