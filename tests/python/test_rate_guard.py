"""The rate guard (oedometer.inertial_number, check_quasi_static): the loading's inertial number
I = strain rate x d x sqrt(f rho / sigma), from the parameters alone, at the lowest stress the
walls are driven to; a density scaling or wall speed that puts it above
loading.max_inertial_number is refused (RateError) before anything is built or written, by the
library and by scripts/oedometer.py (exit 2)."""
import copy
import math
import os
import subprocess
import sys

import pytest

from rockfill.protocol import oedometer
from rockfill.inputs import params

REPO = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))


@pytest.fixture(scope="module")
def study():
    return params.load_study()


def by_hand(p, scale, stress):
    """The docstring's formula, written out: both walls at wall_speed over the nominal height
    H = box.height sqrt(scale); d = 2 x the mean radius of the log-uniform radius distribution
    (density 1/r on [r_min, r_max]: mean (r_max - r_min) / ln(r_max / r_min))."""
    g = p["grains"]
    H = p["box"]["height"] * math.sqrt(scale)
    rate = 2 * p["loading"]["wall_speed"] / H
    mean_r = (g["radius_max"] - g["radius_min"]) / math.log(g["radius_max"] / g["radius_min"])
    return rate * 2 * mean_r * math.sqrt(p["loading"]["density_scaling"] * p["density"] / stress)


def with_loading(p, **kw):
    q = copy.deepcopy(p)
    q["loading"].update(kw)
    return q


def test_inertial_number_by_hand(study):
    # The study's numbers at scale 0.02, 5 kPa: H = 67.03 mm, strain rate 0.2984 /s, d = 27.49 mm.
    assert oedometer.inertial_number(study, 0.02, 5e3) == pytest.approx(5.2546e-3, rel=1e-4)
    for scale, stress, f, v in ((0.02, 5e3, 1.0, 0.01), (1.0, 1e6, 1e4, 0.01), (0.3, 2e3, 50.0, 0.05)):
        p = with_loading(study, density_scaling=f, wall_speed=v)
        assert oedometer.inertial_number(p, scale, stress) == pytest.approx(by_hand(p, scale, stress), rel=1e-12)
    # I grows as sqrt(f), with the wall speed, as 1/sqrt(scale) and as 1/sqrt(stress).
    i0 = oedometer.inertial_number(study, 0.1, 1e4)
    assert oedometer.inertial_number(with_loading(study, density_scaling=100.0), 0.1, 1e4) == pytest.approx(10 * i0)
    assert oedometer.inertial_number(with_loading(study, wall_speed=0.03), 0.1, 1e4) == pytest.approx(3 * i0)
    assert oedometer.inertial_number(study, 0.4, 1e4) == pytest.approx(i0 / 2)
    assert oedometer.inertial_number(study, 0.1, 4e4) == pytest.approx(i0 / 2)


def test_inertial_number_uniform_radii_use_the_arithmetic_mean(study):
    p = copy.deepcopy(study)
    p["grains"]["radius_distribution"] = "uniform"
    g = p["grains"]
    ratio = oedometer.inertial_number(p, 0.1, 1e4) / oedometer.inertial_number(study, 0.1, 1e4)
    log_mean = (g["radius_max"] - g["radius_min"]) / math.log(g["radius_max"] / g["radius_min"])
    assert ratio == pytest.approx(0.5 * (g["radius_min"] + g["radius_max"]) / log_mean, rel=1e-12)


def test_defaults_pass(study):
    for name in params.protocol_names():
        pr = params.load_protocol(name)
        for scale in (0.02, 0.1, 1.0):
            i = oedometer.check_quasi_static(study, scale, pr)
            assert i == pytest.approx(by_hand(study, scale, 5e3), rel=1e-12)  # at the 5 kPa seating
            assert i < study["loading"]["max_inertial_number"]


def test_raised_density_scaling_refused_naming_both_parameters(study):
    pr = params.load_protocol("DU50.1")
    scale, imax = 0.1, study["loading"]["max_inertial_number"]
    f_limit = (imax / by_hand(study, scale, 5e3)) ** 2  # I = imax at this density scaling
    oedometer.check_quasi_static(with_loading(study, density_scaling=0.99 * f_limit), scale, pr)
    p = with_loading(study, density_scaling=1.02 * f_limit)
    with pytest.raises(oedometer.RateError) as e:
        oedometer.check_quasi_static(p, scale, pr)
    msg = str(e.value)
    assert isinstance(e.value, ValueError)
    assert "loading.density_scaling" in msg and "loading.wall_speed" in msg and "loading.max_inertial_number" in msg
    assert f"I = {oedometer.inertial_number(p, scale, 5e3):.3g}" in msg and f"{imax:g}" in msg
    # A faster wall is refused the same way, at the default density scaling.
    with pytest.raises(oedometer.RateError, match="loading.wall_speed"):
        oedometer.check_quasi_static(with_loading(study, wall_speed=10.0), scale, pr)


def test_the_lowest_stress_of_the_protocol_sets_it(study):
    pr = copy.deepcopy(params.load_protocol("DU50.1"))
    pr["stages"].append({"phase": "unloading", "stress": 1e3})  # below the 5 kPa seating
    assert oedometer.check_quasi_static(study, 0.1, pr) == pytest.approx(by_hand(study, 0.1, 1e3), rel=1e-12)
    f = (study["loading"]["max_inertial_number"] / by_hand(study, 0.1, 1e3)) ** 2 * 1.05
    oedometer.check_quasi_static(with_loading(study, density_scaling=f), 0.1, params.load_protocol("DU50.1"))
    with pytest.raises(oedometer.RateError, match="at 1 kPa"):
        oedometer.check_quasi_static(with_loading(study, density_scaling=f), 0.1, pr)


class _Unbuildable:
    """A specimen stand-in: only its header may be read before the rate guard refuses."""
    header = {"scale": 0.02}

    def __getattr__(self, name):
        raise AssertionError(f"the run read specimen.{name} before the rate check")


def test_run_refuses_before_writing(study, tmp_path):
    p = with_loading(study, density_scaling=1e6)
    out = tmp_path / "run"
    with pytest.raises(oedometer.RateError):
        oedometer.run(_Unbuildable(), p, params.load_protocol("DU50.1"), str(out), progress=False, log=lambda m: None)
    assert not out.exists()


def test_cli_exits_2_before_building_or_writing(tmp_path):
    out = tmp_path / "DIR"
    work = tmp_path / "cwd"  # the specimen cache (out/specimens) would be made under the working folder
    work.mkdir()
    r = subprocess.run([sys.executable, os.path.join(REPO, "scripts", "oedometer.py"), "--scale", "0.02", "--set",
                        "loading.density_scaling=1e6", "--out", str(out)], capture_output=True, text=True, timeout=60,
                       cwd=str(work))
    assert r.returncode == 2, r.stderr
    assert "loading.density_scaling" in r.stderr and "loading.max_inertial_number" in r.stderr
    assert "Traceback" not in r.stderr
    assert not out.exists() and list(work.iterdir()) == []


def _cli():
    import importlib.util
    spec = importlib.util.spec_from_file_location("oedometer_cli", os.path.join(REPO, "scripts", "oedometer.py"))
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


class _Reached(Exception):
    pass


def test_cli_checks_a_given_specimen_at_its_own_scale(study, tmp_path, monkeypatch):
    """With --specimen the run is at the file's scale, not --scale's (default 0.1): a density
    scaling fine at scale 1 but not at 0.1 runs, and one too high at the file's scale 0.02 is
    refused although it would pass at --scale 1."""
    import numpy as np

    from rockfill.protocol import checkpoint
    from rockfill.specimen import builder
    monkeypatch.setattr(checkpoint, "stop_on_signals", lambda: None)

    def run(spec, *args, **kw):
        raise _Reached(spec.header["scale"])

    monkeypatch.setattr(oedometer, "run", run)
    a = {"disk_x": np.array([0.01]), "disk_y": np.array([0.01]), "disk_r": np.array([0.01]),
         "disk_clump": np.array([0]), "clump_grain": np.array([0]), "grain_radius": np.array([0.03]),
         "wall_point": np.array([[0.0, 0.0], [0.05, 0.0], [0.0, 0.0], [0.0, 0.05]])}
    for k in ("bond_a", "bond_b"):
        a[k] = np.zeros(0, dtype=np.int64)
    for k in ("bond_fn", "bond_fs", "bond_moment", "bond_intact", "bond_damage"):
        a[k] = np.zeros(0)
    imax = study["loading"]["max_inertial_number"]
    cli = _cli()
    for scale, cli_scale, refused in ((1.0, None, False), (0.02, "1", True)):
        path = str(tmp_path / f"spec{scale}.npz")
        builder.Specimen(dict(a), {"seed": 1, "scale": scale}).save(path)
        f = 0.5 * (imax / by_hand(study, 1.0, 5e3)) ** 2 if not refused else 2 * (imax / by_hand(study, 0.02, 5e3)) ** 2
        argv = ["--specimen", path, "--set", f"loading.density_scaling={f}", "--out", str(tmp_path / "o"), "--quiet"]
        argv += ["--scale", cli_scale] if cli_scale else []
        if refused:
            assert cli.main(argv) == 2
        else:
            with pytest.raises(_Reached):
                cli.main(argv)
        assert not (tmp_path / "o").exists()
