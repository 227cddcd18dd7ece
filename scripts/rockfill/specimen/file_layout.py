"""The layout a specimen file's arrays must have (docs/specimen-format.md), checked on loading so
that a file with arrays of the wrong shape, type or range is refused with a message naming the
file and the array, even when its checksum matches."""
import numpy as np

from rockfill.inputs.params import InputFileError

INTEGER = ("disk_clump", "clump_grain", "bond_a", "bond_b")
PER_DISK = ("disk_x", "disk_y", "disk_r", "disk_clump")
PER_BOND = ("bond_a", "bond_b", "bond_fn", "bond_fs", "bond_moment", "bond_intact", "bond_damage")


def _bad(path, name, msg):
    raise InputFileError(f"{path}: array {name}: {msg}")


def _check_types(path, a):
    for name, v in a.items():
        kinds = "iu" if name in INTEGER else "iuf"
        if v.dtype.kind not in kinds:
            _bad(path, name, f"dtype {v.dtype}: expected {'integers' if name in INTEGER else 'numbers'}")
        if v.dtype.kind == "f" and not np.all(np.isfinite(v)):
            _bad(path, name, "holds NaN or infinite values")
    if a["wall_point"].shape != (4, 2):
        _bad(path, "wall_point", f"shape {a['wall_point'].shape}: expected (4, 2)")
    for group, first in ((PER_DISK, "disk_x"), (PER_BOND, "bond_a"), (("clump_grain",), "clump_grain"),
                         (("grain_radius",), "grain_radius")):
        n = a[first].shape
        for name in group:
            if a[name].ndim != 1 or a[name].shape != n:
                _bad(path, name, f"shape {a[name].shape}: expected ({n[0] if len(n) == 1 else 'n'},) like {first}")


def _check_ranges(path, a):
    n, c = len(a["disk_x"]), len(a["clump_grain"])
    if n == 0 or c == 0:
        _bad(path, "disk_x" if n == 0 else "clump_grain", "empty: a specimen has at least one disk and one clump")
    if np.any(a["disk_r"] <= 0):
        _bad(path, "disk_r", "radii must be > 0")
    clump = a["disk_clump"]
    if clump.min() < 0 or clump.max() >= c or np.any(np.diff(clump) < 0):
        _bad(path, "disk_clump", f"must be consecutive clump numbers in [0, {c})")
    if np.any(np.bincount(clump, minlength=c) == 0):
        _bad(path, "disk_clump", "a clump has no disk")
    if a["clump_grain"].min() < 0:
        _bad(path, "clump_grain", "grain numbers must be >= 0")
    g = int(a["clump_grain"].max()) + 1
    if len(a["grain_radius"]) != g or np.any(a["grain_radius"] <= 0):
        _bad(path, "grain_radius", f"must hold one radius > 0 per grain ({g} grains)")
    for name in ("bond_a", "bond_b"):
        if len(a[name]) and (a[name].min() < 0 or a[name].max() >= n):
            _bad(path, name, f"disk numbers must be in [0, {n})")
    if np.any(a["bond_a"] == a["bond_b"]):
        _bad(path, "bond_a", "a bond joins a disk to itself")
    if not np.all(np.isin(a["bond_intact"], (0, 1))):
        _bad(path, "bond_intact", "must be 0 or 1")
    if np.any((a["bond_damage"] < 0) | (a["bond_damage"] > 1)):
        _bad(path, "bond_damage", "must be in [0, 1]")
    w = a["wall_point"]
    if not (w[0, 0] < w[1, 0] and w[2, 1] < w[3, 1]):
        _bad(path, "wall_point", "walls must enclose a box (left < right, bottom < top)")


def check_arrays(path, arrays):
    """Raise InputFileError if the arrays do not have the specimen layout."""
    _check_types(path, arrays)
    _check_ranges(path, arrays)
