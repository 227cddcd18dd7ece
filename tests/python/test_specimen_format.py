"""The specimen file, format rockfill-specimen/2 (docs/specimen-format.md): the array grain_radius
(the exo-disk radius of each grain, > 0, one per grain) is checked on loading like the others;
a file without it, or of the previous format, is refused naming the file. The void ratios on
the sub-disks and on the grains' envelopes, by hand. A specimen made by hand, no build."""
import io
import json
import math
import zipfile

import numpy as np
import pytest

from rockfill.specimen import builder
from rockfill.inputs.params import InputFileError


def hand_made():
    """Four disks in three clumps of two grains (grain 0: clumps 0, 1; grain 1: clump 2), one
    bond, in a 0.1 m x 0.04 m box."""
    a = {"disk_x": np.array([0.01, 0.03, 0.05, 0.08]), "disk_y": np.array([0.01, 0.01, 0.01, 0.02]),
         "disk_r": np.array([0.01, 0.01, 0.01, 0.015]), "disk_clump": np.array([0, 0, 1, 2]),
         "clump_grain": np.array([0, 0, 1]), "bond_a": np.array([1]), "bond_b": np.array([2]),
         "bond_fn": np.array([0.0]), "bond_fs": np.array([0.0]), "bond_moment": np.array([0.0]),
         "bond_intact": np.array([1.0]), "bond_damage": np.array([0.0]),
         "wall_point": np.array([[0.0, 0.0], [0.1, 0.0], [0.0, 0.0], [0.0, 0.04]]),
         "grain_radius": np.array([0.031, 0.016])}
    return builder.Specimen(a, {"seed": 1, "scale": 0.01})


def saved(spec, tmp_path, name="s.npz"):
    path = str(tmp_path / name)
    spec.save(path)  # the checksum is computed on saving: only the layout check can refuse it
    return path


def test_hand_made_specimen_loads_with_its_void_ratios(tmp_path):
    spec = builder.load(saved(hand_made(), tmp_path))
    assert spec.n_grains == 2 and spec.header["format"] == "rockfill-specimen/2"
    np.testing.assert_array_equal(spec.a["grain_radius"], [0.031, 0.016])
    solid = math.pi * (3 * 0.01 ** 2 + 0.015 ** 2)
    envelope = math.pi * (0.031 ** 2 + 0.016 ** 2)
    assert spec.solid_area() == pytest.approx(solid, rel=1e-12)
    assert spec.envelope_area() == pytest.approx(envelope, rel=1e-12)
    assert spec.void_ratio() == pytest.approx((0.004 - solid) / solid, rel=1e-12)
    assert spec.envelope_void_ratio() == pytest.approx((0.004 - envelope) / envelope, rel=1e-12)


@pytest.mark.parametrize("radii,why", [([0.031], "one radius"), ([0.031, 0.016, 0.02], "one radius"),
                                       ([0.031, 0.0], "> 0"), ([-0.031, 0.016], "> 0"),
                                       ([[0.031, 0.016]], "shape"), ([0.031, np.nan], "NaN")])
def test_bad_grain_radius_refused(tmp_path, radii, why):
    spec = hand_made()
    spec.a["grain_radius"] = np.array(radii, dtype=float)
    path = saved(spec, tmp_path)
    with pytest.raises(InputFileError) as e:
        builder.load(path)
    msg = str(e.value)
    assert msg.startswith(f"{path}: array grain_radius: ") and why in msg, msg


def test_grain_count_follows_clump_grain(tmp_path):
    """A grain_radius of the right length for other grains: clump 2 moved into grain 2 makes
    three grains, and two radii are then too few."""
    spec = hand_made()
    spec.a["clump_grain"] = np.array([0, 0, 2])
    with pytest.raises(InputFileError, match=r"grain_radius: .*\(3 grains\)"):
        builder.load(saved(spec, tmp_path))


def _members(path):
    with zipfile.ZipFile(path) as z:
        return {n: z.read(n) for n in z.namelist()}


def _write(path, members):
    with zipfile.ZipFile(path, "w") as z:
        for n, b in members.items():
            z.writestr(n, b)


def _header_npy(h):
    buf = io.BytesIO()
    np.save(buf, np.frombuffer(json.dumps(h).encode(), dtype=np.uint8))
    return buf.getvalue()


def test_file_without_grain_radius_or_of_format_1_refused(tmp_path):
    path = saved(hand_made(), tmp_path)
    members = _members(path)
    h = json.loads(np.load(io.BytesIO(members["header.npy"])).tobytes().decode())
    missing = tmp_path / "missing.npz"  # a format-2 header over arrays without grain_radius
    _write(missing, {n: b for n, b in members.items() if n != "grain_radius.npy"})
    with pytest.raises(InputFileError, match=f"{missing}: not a readable rockfill specimen"):
        builder.load(str(missing))
    v1 = tmp_path / "v1.npz"  # a format-1 header: refused by its version, naming both
    _write(v1, dict(members, **{"header.npy": _header_npy(dict(h, format="rockfill-specimen/1"))}))
    with pytest.raises(InputFileError, match="rockfill-specimen/1.*rockfill-specimen/2"):
        builder.load(str(v1))
