#!/usr/bin/python3
"""Compare two output folders (oedometer runs, diagnoses, or a folder of them).

    /usr/bin/python3 scripts/compare_outputs.py BEFORE AFTER

Every file must stand in both folders. Files must match byte for byte once each folder's own path
is replaced by a placeholder, except what records when and where a run happened: in JSON the keys
created_utc, code_version and any key ending in _seconds or seconds are skipped, and in CSV every
cell must read the same to the last digit printed. Log files (*.log) are not compared. Exit 0 when
the folders match, 1 when they differ (each difference listed), 2 on bad input. A specimen cache
file is named by a hash of its builder's source (NAME_<12 hex>.npz), so the hash is replaced by a
placeholder in names and contents, and a specimen file's arrays are compared exactly with its
header read as JSON: a change of the code that leaves the specimen alone then compares equal.
"""
import argparse
import json
import os
import re
import sys

SKIPPED_KEYS = ("created_utc", "code_version")
CACHE_KEY = re.compile(rb"_[0-9a-f]{12}\.npz")


def without_cache_key(name):
    return CACHE_KEY.sub(b"_<key>.npz", os.fsencode(name)).decode()


def skipped(key):
    return key in SKIPPED_KEYS or key.endswith("seconds")


def files_under(root):
    found = set()
    for d, _, names in os.walk(root):
        for n in names:
            if not n.endswith(".log"):
                found.add(os.path.relpath(os.path.join(d, n), root))
    return {without_cache_key(f): f for f in found}


def json_differences(a, b, where=""):
    if isinstance(a, dict) and isinstance(b, dict):
        out = []
        for k in sorted(set(a) | set(b)):
            if skipped(k):
                continue
            if k not in a or k not in b:
                out.append(f"{where}/{k}: only in {'after' if k in b else 'before'}")
            else:
                out += json_differences(a[k], b[k], f"{where}/{k}")
        return out
    if isinstance(a, list) and isinstance(b, list):
        if len(a) != len(b):
            return [f"{where}: {len(a)} items before, {len(b)} after"]
        return [d for i, (x, y) in enumerate(zip(a, b)) for d in json_differences(x, y, f"{where}[{i}]")]
    return [] if a == b else [f"{where}: {a!r} before, {b!r} after"]


def npz_differences(a, b):
    """A specimen file: its arrays compared exactly, its JSON header as JSON (so that the code
    version it records is skipped like a manifest's)."""
    import io
    import numpy as np
    za, zb = np.load(io.BytesIO(a)), np.load(io.BytesIO(b))
    if sorted(za.files) != sorted(zb.files):
        return [f"arrays {sorted(za.files)} before, {sorted(zb.files)} after"]
    out = []
    for k in sorted(za.files):
        x, y = za[k], zb[k]
        if k == "header":
            out += json_differences(json.loads(x.tobytes()), json.loads(y.tobytes()), "header")
        elif x.dtype != y.dtype or x.shape != y.shape or x.tobytes() != y.tobytes():
            out.append(f"array {k} differs")
    return out


def text_differences(a, b):
    la, lb = a.splitlines(), b.splitlines()
    for i, (x, y) in enumerate(zip(la, lb)):
        if x != y:
            return [f"line {i + 1}: {x[:120]!r} before, {y[:120]!r} after"]
    return [] if len(la) == len(lb) else [f"{len(la)} lines before, {len(lb)} after"]


def compare_file(rel, before, after, name_a, name_b):
    ra, rb = open(os.path.join(before, name_a), "rb").read(), open(os.path.join(after, name_b), "rb").read()
    ra, rb = (CACHE_KEY.sub(b"_<key>.npz", r.replace(os.fsencode(root), b"<folder>"))
              for r, root in ((ra, before), (rb, after)))
    if ra == rb:
        return []
    if rel.endswith(".npz"):
        return npz_differences(ra, rb)
    if rel.endswith(".json"):
        try:
            return json_differences(json.loads(ra), json.loads(rb))
        except ValueError:
            pass
    try:
        return text_differences(ra.decode(), rb.decode())
    except UnicodeDecodeError:
        return [f"binary files differ ({len(ra)} and {len(rb)} bytes)"]


def compare(before, after):
    """The differences between two folders, as (file, message) pairs; empty when they match."""
    fa, fb = files_under(before), files_under(after)
    out = [(f, "only in before") for f in sorted(fa.keys() - fb)] + [(f, "only in after") for f in sorted(fb.keys() - fa)]
    for rel in sorted(fa.keys() & fb):
        out += [(rel, d) for d in compare_file(rel, before, after, fa[rel], fb[rel])]
    return out


def main(argv):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[1])
    ap.add_argument("before")
    ap.add_argument("after")
    a = ap.parse_args(argv)
    for name, path in (("before", a.before), ("after", a.after)):
        if not os.path.isdir(path):
            print(f"compare_outputs: {name} = {path}: not a folder", file=sys.stderr)
            return 2
    before, after = os.path.abspath(a.before), os.path.abspath(a.after)
    diffs = compare(before, after)
    for rel, msg in diffs:
        print(f"{rel}: {msg}")
    n = len(files_under(before).keys() | files_under(after).keys())
    print(f"{n} files compared: " + ("identical" if not diffs else f"{len({r for r, _ in diffs})} differ"))
    return 1 if diffs else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
