"""One output schema for both engines (docs/run-outputs.md): our engine's run and the stock-YADE
reference, on one tiny specimen and one short protocol (a loading that breaks bonds, a wetting
with its stiffness switch, a lab-time hold, an unloading, two snapshots), write the same files
with the same columns, and every column's values are of its type in rockfill.protocol.outputs
.SCHEMA (int, float or str) in both. The values themselves are not compared (the engines
differ: docs/yade-reference.md)."""
import json
import os
import re
import subprocess

import pytest

from rockfill.inputs import params
from rockfill.protocol import oedometer, outputs
from rockfill.specimen import builder

REPO = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
PROTOCOL = {"format": "rockfill-protocol/1", "name": "schema", "initial": {"relative_humidity": 0.75, "stress": 5e3},
            "stages": [{"phase": "loading", "stress": 1e6}, {"phase": "wetting", "relative_humidity": 1.0},
                       {"phase": "hold", "hours": 1}, {"phase": "unloading", "stress": 300e3}]}
SNAPSHOTS = (1, 4)
MAX_STAGE_STEPS = 60000
INTEGER = re.compile(r"^-?\d+$")


@pytest.fixture(scope="module")
def made():
    return {}


@pytest.fixture
def both_runs(yade, made, tmp_path_factory):
    """Our run's and YADE's output folders (skipped without yade-double: the yade fixture), made
    once for the module."""
    if "runs" not in made:
        made["runs"] = run_both(yade, tmp_path_factory.mktemp("schema"))
    return made["runs"]


def run_both(yade, d):
    """Our run and YADE's of PROTOCOL on a scale-0.02 specimen (6 grains, ~110 sub-disks)."""
    p = params.load_study()
    spec = builder.build(p, scale=0.02, seed=1)
    spec.save(str(d / "spec.npz"))
    (d / "schema.json").write_text(json.dumps(PROTOCOL))
    oedometer.run(spec, p, params.validate_protocol(PROTOCOL), str(d / "rockfill"), progress=False,
                  snapshot_stages=list(SNAPSHOTS), max_stage_steps=MAX_STAGE_STEPS, specimen_path=str(d / "spec.npz"),
                  log=lambda m: None)
    r = subprocess.run([yade, "-n", "-j1", "-x", os.path.join(REPO, "scripts", "yade_reference.py"), "--specimen",
                        str(d / "spec.npz"), "--test", str(d / "schema.json"), "--out", str(d / "yade"),
                        "--max-stage-steps", str(MAX_STAGE_STEPS), "--snapshots", ",".join(map(str, SNAPSHOTS)),
                        "--quiet"], capture_output=True, text=True, timeout=1200)
    assert r.returncode == 0, r.stdout[-3000:] + r.stderr[-3000:]
    return d / "rockfill", d / "yade"


def files(folder):
    return sorted(os.path.relpath(os.path.join(dp, f), folder) for dp, _, names in os.walk(folder) for f in names)


def schema_key(rel):
    """The SCHEMA entry of an output CSV (a snapshot's files share one)."""
    return re.sub(r"stage_\d\d", "stage_NN", rel)


def read_csv(path):
    import csv
    with open(path, newline="") as f:
        lines = list(csv.reader(f))
    return lines[0], lines[1:]


def cell_type(text):
    if INTEGER.match(text):
        return int
    try:
        float(text)
        return float
    except ValueError:
        return str


def column_type(cells):
    """int when every cell is an integer, float when every cell is a number, else str."""
    kinds = {cell_type(c) for c in cells}
    return str if str in kinds else float if float in kinds else int


ALLOWED = {int: {int}, float: {int, float}, str: {str}}  # a float column may hold integral values only


def test_both_engines_write_the_same_files(both_runs):
    ours, yade = both_runs
    assert files(ours) == files(yade)
    expected = {"manifest.json", "curve.png", "curve.csv", "breaks.csv", "packing.csv", "grain_sizes.csv",
                "strong_network.csv", "breakage.png", "index.html"} | {f"forcechains/stage_{s:02d}{x}" for s in SNAPSHOTS
                                         for x in (".csv", "_disks.csv", ".vtp", ".png", "_top.png")}
    assert set(files(ours)) == expected


def test_every_csv_has_the_schema_columns_and_types_in_both_engines(both_runs):
    ours, yade = both_runs
    csvs = [f for f in files(ours) if f.endswith(".csv")]
    assert {schema_key(f) for f in csvs} == set(outputs.SCHEMA)
    for rel in csvs:
        schema = outputs.SCHEMA[schema_key(rel)]
        seen = {}
        for engine, folder in (("rockfill", ours), ("yade", yade)):
            header, rows = read_csv(folder / rel)
            assert header == [c for c, _ in schema], (engine, rel)
            assert rows, f"{engine} {rel}: no rows, so no types to check"
            seen[engine] = {c: column_type([r[k] for r in rows]) for k, c in enumerate(header)}
            for c, kind in schema:
                assert seen[engine][c] in ALLOWED[kind], f"{engine} {rel}: column {c} holds {seen[engine][c].__name__} values, " \
                                                        f"the schema says {kind.__name__}"
        assert {c for c, k in seen["rockfill"].items() if k is str} == {c for c, k in seen["yade"].items() if k is str}, rel


def json_shape(value):
    """A JSON value's type (int, float, str, bool, list, NoneType), and for an object its keys
    with theirs."""
    if isinstance(value, dict):
        return {k: json_shape(v) for k, v in value.items()}
    return type(value).__name__


def test_manifests_have_the_same_entries(both_runs):
    """YADE's manifest has our engine's entries, of the same types, plus its 'yade' section; the
    parameters and the protocol are the inputs (compared whole)."""
    ours, yade = (json.loads((folder / "manifest.json").read_text()) for folder in both_runs)
    assert (ours["engine"], yade["engine"]) == ("rockfill", "yade")
    assert set(yade) == set(ours) | {"yade"}
    assert ours["protocol"] == yade["protocol"] and ours["parameters"] == yade["parameters"]
    for key in sorted(set(ours) - {"protocol", "parameters"}):
        a, b = json_shape(ours[key]), json_shape(yade[key])
        if key == "checkpoints":  # our run's path of its checkpoint file, YADE's null (it takes none)
            a.pop("path"), b.pop("path")
        assert a == b, key


def test_break_modes_are_the_numeric_codes(both_runs):
    for folder in both_runs:
        header, rows = read_csv(folder / "breaks.csv")
        modes = {int(r[header.index("mode")]) for r in rows}
        assert modes and modes <= {1, 2}, folder
