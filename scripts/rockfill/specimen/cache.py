"""A cache of built specimens, shared by scripts/oedometer.py and the study runner: one file per
builder input, scale and seed, so the tests and the rows of a study run the same specimen."""
import hashlib
import json
import os
import time

from rockfill.specimen import builder as specimen

# The per-test sections the builder does not read (only test.radius_multiplier, which converts
# the bond stiffness unit, is kept): a sweep over test properties then shares one specimen.
TEST_ONLY = ("test", "bond_stiffness_by_test", "calibrated", "reading")


def build_parameters(p):
    """The study parameters the specimen builder reads. A builder that starts reading another
    test field fails loudly (KeyError) instead of reusing a specimen built without it."""
    q = {k: v for k, v in p.items() if k not in TEST_ONLY}
    q["test"] = {"radius_multiplier": p["test"]["radius_multiplier"]}
    return q


def specimen_path(p: dict, scale: float, seed: int, cache_dir: str, bond_stiffness: float | None = None) -> str:
    """The cache file for these parameters, scale, seed (and preparation bond stiffness, N/m, when
    not the parameter file's). The key covers the builder's own source too, so a changed builder
    never reuses an old file."""
    if bond_stiffness == p["preparation"]["bond_stiffness"]:
        bond_stiffness = None  # the same preparation: one file (DU50.2's table value is the preparation's)
    with open(specimen.__file__, "rb") as f:
        builder = hashlib.sha256(f.read()).hexdigest()
    inputs = [build_parameters(p), scale, seed, builder] + ([] if bond_stiffness is None else [bond_stiffness])
    key = hashlib.sha256(json.dumps(inputs, sort_keys=True).encode()).hexdigest()[:12]
    kb = "" if bond_stiffness is None else f"_kb{bond_stiffness:g}"
    return os.path.join(cache_dir, f"specimen_scale{scale:g}_seed{seed}{kb}_{key}.npz")


def preparation_bond_stiffness(p: dict, test: str | None = None, shared: bool = False) -> float:
    """The bond stiffness a test's specimen is prepared with: the test's own (bond_stiffness_by_test,
    as the study prepared each test) unless shared or the test has none, then
    preparation.bond_stiffness. None means the parameter file's preparation value."""
    if shared or test is None or test not in p["bond_stiffness_by_test"]:
        return None
    return p["bond_stiffness_by_test"][test]


def specimen_for(p: dict, scale: float, seed: int, cache_dir: str, log, bond_stiffness: float | None = None,
                 status=None) -> tuple:
    """The specimen for these parameters, scale and seed (bond_stiffness: the preparation's bond
    stiffness in the parameter file's unit, default preparation.bond_stiffness): from the cache,
    else built and cached. status: a progress line for the build (runio.StatusLine)."""
    path = specimen_path(p, scale, seed, cache_dir, bond_stiffness)
    if os.path.exists(path):
        log(f"specimen: reusing {path}")
        return specimen.load(path), path
    t = time.perf_counter()
    spec = specimen.build(build_parameters(p), scale=scale, seed=seed, progress=lambda m: log(f"specimen: {m}"),
                          bond_stiffness=bond_stiffness, status=status)
    spec.save(path)
    log(f"specimen: built in {time.perf_counter() - t:.0f} s, saved to {path}")
    return spec, path
