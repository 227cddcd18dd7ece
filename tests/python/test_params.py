"""Study parameter files (docs/study-parameters.md): both readings load; the bond units are given
in one convention (N/m with N, or Pa/m with Pa) and anything else is refused naming the field;
the preparation's and the loading's new parameters are range checked; the removed ones are gone.
A specimen converts the file's bond values to the law's Pa/m and Pa by its reference bond area."""
import copy
import json
import os

import numpy as np
import pytest

from rockfill.inputs import params
from rockfill.specimen import builder
from rockfill.inputs.params import InputFileError

LITERAL = os.path.join(params.DATA, "study-literal.json")


@pytest.fixture(scope="module")
def study():
    return params.load_study()


def refused(p, field):
    """validate_study refuses p with a message naming `field`; returns the message."""
    with pytest.raises(InputFileError) as e:
        params.validate_study(copy.deepcopy(p), "x.json")
    assert f"x.json: {field}: " in str(e.value), str(e.value)
    return str(e.value)


def test_both_study_files_load():
    calibrated = params.load_study()
    literal = params.load_study(LITERAL)
    assert (calibrated["bond_stiffness_units"], calibrated["bond_strength_units"]) == ("N/m", "N")
    assert (literal["bond_stiffness_units"], literal["bond_strength_units"]) == ("Pa/m", "Pa")
    # The two readings differ in the bonds' units, not in the study's tables.
    for k in ("box", "grains", "density", "generation", "bond_stiffness_by_test"):
        assert calibrated[k] == literal[k], k
    assert literal["test"]["bond_strength"] == 1e3 and literal["preparation"]["bond_strength"] == 1e9


@pytest.mark.parametrize("field", ["bond_stiffness_units", "bond_strength_units"])
def test_missing_bond_unit_refused(study, field):
    p = copy.deepcopy(study)
    del p[field]
    assert "missing" in refused(p, field)


@pytest.mark.parametrize("field,value", [("bond_stiffness_units", "kN/m"), ("bond_stiffness_units", "N"),
                                         ("bond_strength_units", "MPa"), ("bond_strength_units", "N/m"),
                                         ("bond_stiffness_units", None), ("bond_strength_units", 1.0),
                                         ("bond_stiffness_units", ["N/m"]), ("bond_strength_units", {"N": 1})])
def test_unknown_bond_unit_refused(study, field, value):
    """An unknown unit, or not a string at all (a list or an object is refused too, not a
    TypeError)."""
    msg = refused(dict(study, **{field: value}), field)
    assert "allowed" in msg


@pytest.mark.parametrize("stiffness,strength", [("N/m", "Pa"), ("Pa/m", "N")])
def test_mixed_bond_units_refused(study, stiffness, strength):
    msg = refused(dict(study, bond_stiffness_units=stiffness, bond_strength_units=strength), "bond_strength_units")
    assert "bond_stiffness_units" in msg and "inconsistent" in msg


@pytest.mark.parametrize("stiffness,strength", [("N/m", "N"), ("Pa/m", "Pa")])
def test_consistent_bond_units_accepted(study, stiffness, strength):
    p = params.validate_study(dict(copy.deepcopy(study), bond_stiffness_units=stiffness, bond_strength_units=strength))
    assert (p["bond_stiffness_units"], p["bond_strength_units"]) == (stiffness, strength)


@pytest.mark.parametrize("name,bad,good", [
    ("preparation.coordination", [-0.5, 12.5, "4"], [0, 4.5, 12]),
    ("preparation.relax_steps", [-1, 1.5, True, "100"], [0, 20000]),
    ("preparation.density_scaling", [0.5, 0, 1.5e8], [1, 1e4, 1e8]),
    ("loading.density_scaling", [0.99, -1, 1e9], [1, 100, 1e8]),
    ("loading.max_inertial_number", [0, -1e-3], [1e-4, 0.5]),
])
def test_new_parameters_range_checked(study, name, bad, good):
    for v in bad:
        with pytest.raises(InputFileError, match=f"parameters after overrides: {name}: "):
            params.override(study, [f"{name}={json.dumps(v)}"])  # as --set NAME=VALUE gives it
    for v in good:
        group, key = name.split(".")
        assert params.override(study, [f"{name}={v}"])[group][key] == v


@pytest.mark.parametrize("name", ["preparation.coordination", "preparation.relax_steps",
                                  "preparation.density_scaling", "loading.density_scaling",
                                  "loading.max_inertial_number"])
def test_new_parameters_required(study, name):
    p = copy.deepcopy(study)
    group, key = name.split(".")
    del p[group][key]
    refused(p, name)


@pytest.mark.parametrize("name", ["preparation.stress", "preparation.unloading_speed", "preparation.jammed_unbalanced"])
def test_removed_parameters_are_gone(study, name):
    for p in (study, params.load_study(LITERAL)):
        with pytest.raises(InputFileError, match="no such parameter"):
            params.override(p, [f"{name}=1"])


def _two_disk_specimen(r=0.002):
    a = {"disk_r": np.array([r, 3 * r])}
    return builder.Specimen(a, {})


@pytest.mark.parametrize("path", [None, LITERAL])
def test_specimen_converts_bond_values_by_the_reference_area(path):
    """N/m and N are per bond of the mean sub-disk size: divided by A = 2 lambda r_mean (unit
    thickness); Pa/m and Pa are the law's own and pass unchanged."""
    p = params.load_study(path)
    spec = _two_disk_specimen()
    area = 2.0 * p["test"]["radius_multiplier"] * 0.004
    assert spec.bond_area_ref(p) == pytest.approx(area, rel=1e-12)
    per_bond = p["bond_stiffness_units"] == "N/m"
    assert spec.bond_stiffness(p, 1e8) == pytest.approx(1e8 / area if per_bond else 1e8, rel=1e-12)
    assert spec.bond_strength(p, 1e3) == pytest.approx(1e3 / area if per_bond else 1e3, rel=1e-12)
    for stage in ("preparation", "test"):
        grain, wall = spec.materials(p, stage)
        assert grain.bondKn == pytest.approx(spec.bond_stiffness(p, p["preparation"]["bond_stiffness"]), rel=1e-12)
        assert grain.bondTensile == pytest.approx(spec.bond_strength(p, p[stage]["bond_strength"]), rel=1e-12)
        assert grain.kn == p[stage]["normal_stiffness"] and wall.kn == p[stage]["wall_stiffness"]
    grain, _ = spec.materials(p, "test", bond_stiffness=p["bond_stiffness_by_test"]["DU50.3"])
    assert grain.bondKn == pytest.approx(spec.bond_stiffness(p, 1.1e8), rel=1e-12)
