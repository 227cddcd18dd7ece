"""The columns of the scene's tables are defined once, in C++ next to each record type, and
exported by _rockfill: the package uses the exported names, and every table the engine returns
has exactly one value per exported column."""
import numpy as np

import rockfill as rf
from rockfill import _rockfill as _rf

EXPORTED = ("CONTACT_COLUMNS", "WALL_CONTACT_COLUMNS", "BOND_COLUMNS", "BREAK_EVENT_COLUMNS", "SUCTION_CHANGE_COLUMNS")


def scene_with_every_table():
    """A wall under two grains of three bonded disks; one bond pulled apart (a break event) and
    one change of suction (a log entry)."""
    S = rf.Scene()
    m = S.addMaterial(rf.BondedClumpMat(density=2000, kn=1e7, ks=1e7, mu=0.5, bondKn=1e9, bondKs=1e9,
                                        bondTensile=1e6, bondShear=1e6, radiusMultiplier=0.5))
    r = 0.01
    ids = S.addDisks(np.arange(6) * 2 * r, np.full(6, r), np.full(6, r), m)
    S.addWall(0.0, 0.0, 0.0, 1.0, m)
    S.setGrains(np.array([0, 0, 0, 1, 1, 1], dtype=float))
    S.engines = rf.defaultEngines(damping=0.7)
    S.bondGrains()
    S.setSuction(1e6)
    for b in ids[:2]:
        S.setBodyBlocked(int(b), 7)
    S.setBodyVelocity(int(ids[1]), 0.5, 0.0, 0.0)
    S.dt = 0.2 * S.criticalDt()
    S.run(400)
    return S


def test_exported_columns_are_tuples_of_distinct_names():
    for name in EXPORTED:
        cols = getattr(_rf, name)
        assert isinstance(cols, tuple) and cols, name
        assert all(isinstance(c, str) and c for c in cols), name
        assert len(set(cols)) == len(cols), name


def test_the_package_uses_the_exported_columns():
    assert rf.CONTACT_COLUMNS == _rf.CONTACT_COLUMNS
    assert rf.WALL_CONTACT_COLUMNS == _rf.WALL_CONTACT_COLUMNS
    assert rf.BOND_COLUMNS == _rf.BOND_COLUMNS
    assert rf.BREAK_COLUMNS == _rf.BREAK_EVENT_COLUMNS


def test_every_table_has_one_value_per_exported_column():
    S = scene_with_every_table()
    tables = {"CONTACT_COLUMNS": (S._contactTable(True), S.contacts(all=True)),
              "WALL_CONTACT_COLUMNS": (S._wallContactTable(True), S.wallContacts(all=True)),
              "BOND_COLUMNS": (S._bondTable(), S.bonds()),
              "BREAK_EVENT_COLUMNS": (S._breakTable(), S.breakEvents())}
    rows = {"CONTACT_COLUMNS": S.nPairs - len(S.wallContacts(all=True)["wall"]),
            "WALL_CONTACT_COLUMNS": 6, "BOND_COLUMNS": S.nBonds, "BREAK_EVENT_COLUMNS": S.nBrokenBonds}
    for name, (raw, table) in tables.items():
        cols = getattr(_rf, name)
        assert rows[name] >= 1, name
        assert len(raw) == 8 * len(cols) * rows[name], name
        assert tuple(table) == cols, name
        assert all(np.shape(v) == (rows[name],) for v in table.values()), name
    # Spot checks that the values sit under their names.
    assert np.all(tables["WALL_CONTACT_COLUMNS"][1]["wall"] == 0)
    np.testing.assert_allclose(tables["BOND_COLUMNS"][1]["radius"], 0.005)
    assert set(tables["BREAK_EVENT_COLUMNS"][1]["mode"]) <= {1, 2}
    log = S.suctionLog()
    assert len(log) == 1
    assert tuple(log[0]) == _rf.SUCTION_CHANGE_COLUMNS
    assert log[0]["after"] == 1e6 and log[0]["before"] == 0.0
