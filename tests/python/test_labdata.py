"""The lab-data loaders (rockfill.inputs.labdata, docs/lab-data.md): lab tables with their sidecars
and the study's reported facts; every error names the file, the row or fact and the field."""
import json
import os
import re

import pytest

from rockfill.inputs import labdata
from rockfill.inputs.params import InputFileError

REPO = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))




HEADER = "test,stage,phase,sigma_v_kPa,e,eps_v,rh,suction_MPa,time_in_stage_h,sigma_e,kind,note"


GOOD_ROWS = [  # a made-up table for the loader's tests only (tmp_path), not lab data
    "DU50.2,0,seating,5,0.300,0,0.75,,24,0.002,measured,",
    "DU50.2,1,loading,100,0.295,,0.75,,24,0.002,measured,",
    "DU50.2,2,loading,200,0.290,,0.75,,24,0.002,measured,",
    "DU50.2,11,unloading,800,0.270,,0.75,,24,0.002,measured,",
    "DU50.2,12,unloading,600,0.271,,,38.9,24,0.002,measured,",
    "DU50.2,19,wetting,1000,0.268,,1.0,,0,0.002,measured,",
    "DU50.2,20,hold,1000,0.266,,1.0,,120,0.002,reported,from a sentence",
]


def write_table(folder, rows, header=HEADER, **sidecar):
    meta = {"format": "rockfill-lab/1", "test": "DU50.2", "source": "test fixture", "notes": "made up",
            "uncertainty_of": "e", "units": {"sigma_v_kPa": "kPa", "e": "-"}}
    meta.update(sidecar)
    path = folder / "DU50.2.csv"
    path.write_text("\n".join([header] + rows) + "\n", encoding="utf-8")
    (folder / "DU50.2.json").write_text(json.dumps(meta), encoding="utf-8")
    return str(path)


def with_cell(row, column, value):
    cells = row.split(",")
    cells[HEADER.split(",").index(column)] = value
    return ",".join(cells)


def test_a_valid_table_loads_with_suction_and_humidity_filled(tmp_path):
    frame, meta = labdata.load_lab(write_table(tmp_path, GOOD_ROWS))
    assert len(frame) == 7 and meta["measured_rows"] == 6 and frame["stage"].dtype.kind == "i"
    assert frame["suction_MPa"].iloc[0] == pytest.approx(38.9, abs=0.05)  # Kelvin at 20 C, RH 0.75
    assert frame["rh"].iloc[4] == pytest.approx(0.75, abs=1e-3)
    assert frame["suction_MPa"].iloc[5] == 0.0


@pytest.mark.parametrize("row, column, value, field, message", [
    (2, "phase", "compression", "phase", "unknown phase label"),
    (2, "sigma_e", "0", "sigma_e", "must be > 0"),
    (2, "sigma_e", "-0.001", "sigma_e", "must be > 0"),
    (3, "sigma_e", "inf", "sigma_e", "not finite"),
    (2, "rh", "1.2", "rh", "(0, 1]"),
    (2, "rh", "75", "rh", "(0, 1]"),
    (3, "test", "DU50.9", "test", "no protocol"),
    (3, "test", "DU50.1", "test", "the sidecar says"),
    (3, "stage", "26", "stage", "outside the protocol"),
    (3, "stage", "2.5", "stage", "not an integer"),
    (3, "phase", "unloading", "phase", "is a loading stage"),
    (3, "sigma_v_kPa", "50", "sigma_v_kPa", "decreases within a loading phase"),
    (5, "sigma_v_kPa", "900", "sigma_v_kPa", "increases within an unloading phase"),
    (2, "e", "0.29x", "e", "is not a number"),
    (2, "e", "", "e", "missing value"),
    (2, "time_in_stage_h", "abc", "time_in_stage_h", "is not a number"),
    (4, "kind", "digitised", "kind", "allowed measured, reported"),
])
def test_bad_cells_name_file_row_and_field(tmp_path, row, column, value, field, message):
    rows = list(GOOD_ROWS)
    rows[row - 1] = with_cell(rows[row - 1], column, value)
    path = write_table(tmp_path, rows)
    with pytest.raises(InputFileError) as err:
        labdata.load_lab(path)
    text = str(err.value)
    assert text.startswith(path) and f"row {row}: {field}:" in text and message in text, text


@pytest.mark.parametrize("drop, message", [("sigma_e", "missing column"), ("phase", "missing column"),
                                           ("e", "sidecar says sigma_e")])
def test_missing_columns_are_named(tmp_path, drop, message):
    keep = [i for i, c in enumerate(HEADER.split(",")) if c != drop]
    cut = lambda line: ",".join(line.split(",")[i] for i in keep)  # noqa: E731
    path = write_table(tmp_path, [cut(r) for r in GOOD_ROWS], header=cut(HEADER))
    with pytest.raises(InputFileError, match=re.escape(f"{path}: header: {drop}: ") + ".*" + message):
        labdata.load_lab(path)


@pytest.mark.parametrize("sidecar, field, message", [
    ({"test": "DU50.7"}, "test", "no protocol for this test"),
    ({"format": "rockfill-lab/0"}, "format", "expected 'rockfill-lab/1'"),
    ({"uncertainty_of": "sigma_v_kPa"}, "uncertainty_of", "allowed e, eps_v"),
    ({"units": {"sigma_v_kPa": "MPa"}}, "units.sigma_v_kPa", "no conversion"),
    ({"source": ""}, "source", "missing or empty"),
    ({"uncertainty": 0.1}, "uncertainty", "unknown field"),
    ({"specimen_cv": 1.5}, "specimen_cv", "a number in [0, 1)"),
    ({"specimen_cv": "10 %"}, "specimen_cv", "relative spread"),
    ({"example": "yes"}, "example", "true for a table made up as an example"),
])
def test_bad_sidecars_name_file_and_field(tmp_path, sidecar, field, message):
    path = write_table(tmp_path, GOOD_ROWS, **sidecar)
    with pytest.raises(InputFileError, match=re.escape(f"{labdata.sidecar_path(path)}: sidecar: {field}: ") + ".*"
                       + re.escape(message)):
        labdata.load_lab(path)


def test_ragged_rows_and_stage_order(tmp_path):
    with pytest.raises(InputFileError, match=r"row 2: cells: 11 cells"):
        labdata.load_lab(write_table(tmp_path, [GOOD_ROWS[0], GOOD_ROWS[1].rsplit(",", 1)[0]]))
    with pytest.raises(InputFileError, match=r"row 2: stage: 0 after stage 1"):
        labdata.load_lab(write_table(tmp_path, [GOOD_ROWS[1], GOOD_ROWS[0]]))


@pytest.mark.parametrize("change, field, message", [
    ({"kind": "measured"}, "kind", "'reported'"),
    ({"sigma": 0}, "sigma", "must be a finite number > 0"),
    ({"tests": ["DU50.2", "XX"]}, "test", "no protocol"),
    ({"stages": [19, 40]}, "stages", "outside the protocol"),
    ({"relation": "order"}, "value", "an ordering is a list"),
    ({"origin": "model"}, "origin", "allowed lab, numerical"),
    ({"quote": ""}, "quote", "missing or empty"),
])
def test_bad_facts_name_file_fact_and_field(tmp_path, change, field, message):
    doc = labdata.load_facts()
    doc["facts"][0].update(change)
    path = tmp_path / "facts.json"
    path.write_text(json.dumps(doc), encoding="utf-8")
    with pytest.raises(InputFileError, match=re.escape(f"{path}: fact 1 (DU50.2.collapse_on_flooding): {field}: ")
                       + ".*" + re.escape(message)):
        labdata.load_facts(str(path))


def test_shipped_lab_tables_load_and_name_their_test():
    tables = labdata.load_all_lab()
    assert sorted(tables) == ["DU50.1", "DU50.2", "DU50.3"]
    for test, (frame, meta) in tables.items():
        assert os.path.basename(meta["path"]) == test + ".csv"
        assert list(frame.columns) == list(labdata.COLUMNS) and (frame["test"] == test).all()


def test_shipped_facts_load_and_are_statements_of_the_study():
    doc = labdata.load_facts()
    facts = labdata.facts_by_id(doc)
    for key in ("DU50.2.collapse_on_flooding", "DU50.2.clastic_yield", "compressibility_order", "broken_bonds_at_1MPa"):
        assert key in facts
    assert all(f["kind"] == "reported" for f in doc["facts"])
    assert facts["broken_bonds_at_1MPa"]["origin"] == "numerical"
    collapse = facts["DU50.2.collapse_on_flooding"]
    assert collapse["value"] == pytest.approx(collapse["inputs"]["displacement_mm"] / collapse["inputs"]["height_mm"],
                                              rel=1e-3)
    assert facts["compressibility_order"]["value"] == ["DU50.3", "DU50.2", "DU50.1"]


def test_fact_checks():
    facts = labdata.facts_by_id(labdata.load_facts())
    bonds, collapse = facts["broken_bonds_at_1MPa"], facts["DU50.2.collapse_on_flooding"]
    assert labdata.fact_zscore(bonds, 0.05) == 0.0 and labdata.fact_zscore(bonds, 0.16) == pytest.approx(3.0)
    assert labdata.fact_zscore(collapse, collapse["value"] + 2 * collapse["sigma"]) == pytest.approx(2.0)
    order = facts["compressibility_order"]
    assert labdata.order_holds(order, {"DU50.1": 1.0, "DU50.2": 2.0, "DU50.3": 3.0})
    assert not labdata.order_holds(order, {"DU50.1": 2.5, "DU50.2": 2.0, "DU50.3": 3.0})


def test_optional_specimen_spread_and_example_label(tmp_path):
    _, meta = labdata.load_lab(write_table(tmp_path, GOOD_ROWS, specimen_cv=0.05, example=True))
    assert meta["specimen_cv"] == 0.05 and meta["example"] is True


def test_the_shipped_example_is_labelled_and_loads_with_its_specimen_spread():
    import os
    repo = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
    frame, meta = labdata.load_lab(os.path.join(repo, "data", "lab", "example", "DU50.2-example.csv"))
    assert meta["example"] is True and "EXAMPLE" in meta["source"] and 0 < meta["specimen_cv"] < 1
    assert meta["rows"] == len(frame) > 20 and set(labdata.load_all_lab()) == {"DU50.1", "DU50.2", "DU50.3"}
