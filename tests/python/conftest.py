import os
import shutil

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
