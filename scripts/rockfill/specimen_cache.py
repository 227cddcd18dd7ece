"""A cache of built specimens, shared by scripts/oedometer.py and the study runner: one file per
builder input, scale and seed, so the tests and the rows of a study run the same specimen."""
import hashlib
import json
import os
import time

from . import specimen

# The per-test sections the builder does not read (only test.radius_multiplier, which converts
# the bond stiffness unit, is kept): a sweep over test properties then shares one specimen.
TEST_ONLY = ("test", "bond_stiffness_by_test")


def build_parameters(p):
    """The study parameters the specimen builder reads. A builder that starts reading another
    test field fails loudly (KeyError) instead of reusing a specimen built without it."""
    q = {k: v for k, v in p.items() if k not in TEST_ONLY}
    q["test"] = {"radius_multiplier": p["test"]["radius_multiplier"]}
    return q


def specimen_path(p, scale, seed, cache_dir, bond_stiffness=None):
    """The cache file for these parameters, scale, seed (and preparation bond stiffness, N/m, when
    not the parameter file's). The key covers the builder's own source too, so a changed builder
    never reuses an old file."""
    with open(specimen.__file__, "rb") as f:
        builder = hashlib.sha256(f.read()).hexdigest()
    inputs = [build_parameters(p), scale, seed, builder] + ([] if bond_stiffness is None else [bond_stiffness])
    key = hashlib.sha256(json.dumps(inputs, sort_keys=True).encode()).hexdigest()[:12]
    kb = "" if bond_stiffness is None else f"_kb{bond_stiffness:g}"
    return os.path.join(cache_dir, f"specimen_scale{scale:g}_seed{seed}{kb}_{key}.npz")


def specimen_for(p, scale, seed, cache_dir, log, bond_stiffness=None):
    """The specimen for these parameters, scale and seed (bond_stiffness: the preparation's bond
    stiffness in N/m, default preparation.bond_stiffness): from the cache, else built and cached."""
    path = specimen_path(p, scale, seed, cache_dir, bond_stiffness)
    if os.path.exists(path):
        log(f"specimen: reusing {path}")
        return specimen.load(path), path
    t = time.perf_counter()
    spec = specimen.build(build_parameters(p), scale=scale, seed=seed, progress=lambda m: log(f"specimen: {m}"),
                          bond_stiffness=bond_stiffness)
    spec.save(path)
    log(f"specimen: built in {time.perf_counter() - t:.0f} s, saved to {path}")
    return spec, path
