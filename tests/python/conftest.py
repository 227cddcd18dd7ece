import math
import os
import re
import shutil

import numpy as np
import pytest

REPO = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
SCRIPTS = os.path.join(REPO, "scripts")
# pytest imports the checkout's package (pytest.ini: pythonpath); the scripts the tests start, in
# /usr/bin/python3 or yade-double, import it too rather than an installed copy.
os.environ["PYTHONPATH"] = os.pathsep.join([SCRIPTS] + [p for p in os.environ.get("PYTHONPATH", "").split(os.pathsep) if p])


def yade_executable():
    return shutil.which("yade-double")


@pytest.fixture
def yade():
    exe = yade_executable()
    if exe is None:
        pytest.skip("stock YADE (yade-double) is not installed: cross-check skipped; install it with apt-get install yade")
    return exe


@pytest.fixture(scope="session")
def small_specimen(tmp_path_factory):
    """A small study specimen (scale 0.05: 16 grains, ~300 sub-disks), built once per session."""
    from rockfill.inputs import params
    from rockfill.specimen import builder
    p = params.load_study()
    spec = builder.build(p, scale=0.05, seed=1)
    path = tmp_path_factory.mktemp("specimen") / "small.npz"
    spec.save(str(path))
    return p, spec, str(path)


@pytest.fixture
def failed_run_log():
    """check(stderr, start, *in_log) -> the log path: stderr is one line, beginning with `start` and
    ending '; traceback in LOG', with no Python traceback; LOG holds the traceback and each of
    in_log (test_study.py, test_diagnosis_twin.py)."""
    def check(err, start, *in_log):
        lines = err.strip().splitlines()
        assert len(lines) == 1 and lines[0].startswith(start), err
        assert "Traceback" not in err, err
        m = re.search(r"; traceback in (.+)$", lines[0])
        assert m, lines[0]
        with open(m.group(1)) as f:
            text = f.read()
        assert "Traceback (most recent call last)" in text, text
        for part in in_log:
            assert part in text, (part, text)
        return m.group(1)
    return check


# ---------------------------------------------------------------- shared by the statistics tests
def _binomial_se(p, n):
    return math.sqrt(p * (1 - p) / n)


@pytest.fixture
def binomial_se():
    """The standard error of a proportion p over n trials, binomial_se(p, n): the tolerances of the
    statistics tests, which allow a few of them."""
    return _binomial_se


def _all_or_nothing(seed):
    """18 runs at strength 0 (the base's: exactly 0) and 12 above it that collapse by 15 where the
    strength exceeds the calibration input, in 4 of 5 packings: the DEM's flooding collapse."""
    rng = np.random.default_rng(seed)
    X0 = np.column_stack([rng.uniform(size=18), np.zeros(18)])
    X1 = rng.uniform(size=(12, 2))
    hit = (X1[:, 0] < X1[:, 1]) & (rng.uniform(size=12) < 0.8)
    return np.vstack([X0, X1]), np.concatenate([np.zeros(18), np.where(hit, 15.0, 0.0)])


@pytest.fixture
def all_or_nothing():
    """all_or_nothing(seed) -> (X, y): two-input runs (calibration, strength) of an effect that acts
    all or nothing (test_diagnosis_emulator.py, test_diagnosis_designs.py)."""
    return _all_or_nothing
