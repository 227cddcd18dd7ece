"""The study runner (rockfill.study.runner, docs/study.md): local pool, resuming, failed rows, a
real dask cluster on loopback, and yade-double-batch (the table and sweep formats:
test_study_table.py). Runs are tiny (scale 0.02-0.03, a three-stage protocol, a few thousand
steps per stage): the numbers are not physics, only reproducible."""
import json
import os
import re
import shutil
import socket
import subprocess
import sys
import time

import numpy as np
import pytest

from rockfill.protocol import oedometer
from rockfill.inputs import params
from rockfill.specimen import builder
from rockfill.study import runner, table as studytable
from rockfill.inputs.params import InputFileError
from rockfill.specimen.cache import specimen_for, specimen_path

REPO = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
SCRIPTS = os.path.join(REPO, "scripts")
STEPS = 3000
TINY = {"format": "rockfill-protocol/1", "name": "tiny", "initial": {"relative_humidity": 0.5, "stress": 5e3},
        "stages": [{"phase": "loading", "stress": 50e3}, {"phase": "loading", "stress": 100e3},
                   {"phase": "unloading", "stress": 50e3}]}
TABLE = """\
# four tiny runs
test.friction   test.bond_strength  test         scale    seed    description
0.3             1e6                 'tiny.json'  {scale}  {seed}  soft      # a comment
0.5             =                   =            =        =       soft-rough
0.5             3e5                 'tiny.json'  {scale}  {seed}  weaker
0.7             1e9                 "tiny.json"  {scale}  {seed}  strong
"""
BAD_ROW = "-1              1e6                 'tiny.json'  {scale}  {seed}  bad\n"  # line 7
CANDIDATES = [(0.03, 1), (0.02, 2), (0.02, 1), (0.03, 2)]


def write(path, text):
    path.write_text(text)
    return str(path)


@pytest.fixture(scope="module")
def folder(tmp_path_factory):
    d = tmp_path_factory.mktemp("study")
    (d / "tiny.json").write_text(json.dumps(TINY))
    return d


@pytest.fixture(scope="module")
def spec(folder):
    """{scale, seed} of a specimen that builds, cached for every study here: these tests are about
    the study machinery, not about one packing's preparation (test_oedometer.py covers that)."""
    p = params.load_study()
    errors = []
    for scale, seed in CANDIDATES:
        try:
            specimen_for(p, scale, seed, str(folder / "specimens"), lambda m: None)
            return {"scale": scale, "seed": seed}
        except builder.PreparationError as e:
            errors.append(f"scale {scale} seed {seed}: {e}")
    pytest.fail("no small specimen could be prepared: " + "; ".join(errors))


def run_cli(*args):
    return subprocess.run([sys.executable, os.path.join(SCRIPTS, "study.py"), *args], capture_output=True, text=True,
                          timeout=300)


def numeric_outputs(path):
    """results.csv without the run times (the rest must be bit-identical between hosts)."""
    return [{k: v for k, v in r.items() if k != "run_seconds"} for r in runner.read_results(path)]


@pytest.fixture(scope="module")
def local(folder, spec):
    """The four-row table run once on a local pool of two workers, through the CLI."""
    table = write(folder / "four.table", TABLE.format(**spec))
    out = folder / "local"
    r = run_cli(table, "--out", str(out), "--workers", "2", "--specimens", str(folder / "specimens"),
                "--max-stage-steps", str(STEPS), "--quiet")
    assert r.returncode == 0, r.stderr
    return table, str(out), numeric_outputs(out / "results.csv")


def again(table, out, folder, **kw):
    return runner.run_study(table, out, workers=2, max_stage_steps=STEPS, specimens=str(folder / "specimens"),
                           progress=False, log=lambda m: None, **kw)


# ---------------------------------------------------------------- running, resuming
def test_local_pool_runs_every_row(local):
    table, out, rows = local
    assert [r["index"] for r in rows] == ["1", "2", "3", "4"] and {r["status"] for r in rows} == {"ok"}
    assert [r["test.friction"] for r in rows] == ["0.3", "0.5", "0.5", "0.7"]
    assert rows[1]["test.bond_strength"] == "1000000.0" and rows[1]["test"] == "tiny.json"  # '=' repeats
    assert [r["line"] for r in rows] == ["3", "4", "5", "6"] and rows[0]["description"] == "soft"
    assert len({r["key"] for r in rows}) == 4
    for r in rows:
        m = json.load(open(os.path.join(out, "runs", r["key"], "manifest.json")))
        assert m["status"] == "finished" and m["study"]["key"] == r["key"]
        assert m["parameters"]["test"]["friction"] == float(r["test.friction"])
        curve = oedometer.read_curve(os.path.join(out, "runs", r["key"], "curve.csv"))
        assert float(r["e_final"]) == pytest.approx(float(curve["e"][-1]), rel=1e-9)
        assert int(r["broken_bonds"]) == int(curve["broken_bonds"][-1])
    assert os.path.getsize(os.path.join(out, "summary.png")) > 1000
    assert not [f for f in os.listdir(out) if f.startswith(".tmp-")]


def test_rerun_skips_every_finished_row(local, folder):
    table, out, rows = local
    rep = again(table, out, folder)
    assert rep.ran == [] and rep.skipped == [1, 2, 3, 4]
    assert numeric_outputs(os.path.join(out, "results.csv")) == rows


def test_deleting_one_result_reruns_only_that_row(local, folder):
    table, out, rows = local
    keys = [r["key"] for r in rows]
    os.remove(os.path.join(out, "runs", keys[2], "manifest.json"))
    before = {k: os.path.getmtime(os.path.join(out, "runs", k, "manifest.json")) for k in keys if k != keys[2]}
    rep = again(table, out, folder)
    assert rep.ran == [3] and rep.skipped == [1, 2, 4]
    assert before == {k: os.path.getmtime(os.path.join(out, "runs", k, "manifest.json")) for k in before}
    assert numeric_outputs(os.path.join(out, "results.csv")) == rows  # the same numbers again


def test_invalid_row_is_reported_and_the_others_finish(local, folder, spec):
    _, out, rows = local
    table = write(folder / "five.table", (TABLE + BAD_ROW).format(**spec))
    r = run_cli(table, "--out", out, "--workers", "2", "--specimens", str(folder / "specimens"),
                "--max-stage-steps", str(STEPS), "--quiet")
    assert r.returncode == 1 and "row 5 failed" in r.stderr
    res = runner.read_results(os.path.join(out, "results.csv"))
    assert [x["status"] for x in res] == ["ok"] * 4 + ["failed"]
    assert f"{table}: line 7" in res[4]["error"] and "test.friction" in res[4]["error"] and "-1" in res[4]["error"]
    assert [x["key"] for x in res[:4]] == [x["key"] for x in rows]


def test_exception_in_a_run_fails_that_row_only(folder, spec, monkeypatch):
    """A sweep (grid of two rows) run in this process; the run of one row raises."""
    sweep = {"format": "rockfill-sweep/1", "method": "grid", "parameters": {"test.friction": [0.3, 0.4]},
             "fixed": dict(spec, test=str(folder / "tiny.json"))}
    path = write(folder / "grid.json", json.dumps(sweep))
    real = oedometer.run

    def flaky(spec, p, *a, **kw):
        if p["test"]["friction"] == 0.4:
            raise RuntimeError("boom")
        return real(spec, p, *a, **kw)
    monkeypatch.setattr(oedometer, "run", flaky)
    rep = runner.run_study(path, str(folder / "grid"), workers=1, max_stage_steps=STEPS,
                          specimens=str(folder / "specimens"), progress=False, log=lambda m: None)
    assert [r["status"] for r in rep.results] == ["ok", "failed"] and rep.failed == [2]
    assert rep.results[1]["error"] == "RuntimeError: boom" and rep.results[0]["log"] is None
    assert rep.results[1]["log"] == os.path.join(folder, "grid", "runs", rep.results[1]["key"], "run.log")
    with open(rep.results[1]["log"]) as f:
        assert 'raise RuntimeError("boom")' in f.read()  # the traceback, after the run's own messages
    monkeypatch.setattr(oedometer, "run", real)
    rep = runner.run_study(path, str(folder / "grid"), workers=1, max_stage_steps=STEPS,
                          specimens=str(folder / "specimens"), progress=False, log=lambda m: None)
    assert rep.ran == [2] and rep.failed == []  # a failed row runs again on a rerun


def _fail(*args, **kw):
    raise RuntimeError("injected failure")


def test_a_failed_run_is_one_line_on_the_command_line_naming_its_log(folder, spec, monkeypatch, capsys,
                                                                      failed_run_log):
    """study.py (in this process, one worker, so that the run can be made to raise): exit status 1,
    one line on stderr naming the row and its log, no traceback; the log holds the traceback."""
    import study as study_cli
    path = write(folder / "one.table", "test.friction test scale seed\n0.45 'tiny.json' {scale} {seed}\n".format(**spec))
    monkeypatch.setattr(oedometer, "run", _fail)
    code = study_cli.main([path, "--out", str(folder / "one"), "--workers", "1", "--specimens", str(folder / "specimens"),
                           "--max-stage-steps", str(STEPS), "--quiet"])
    assert code == 1
    log = failed_run_log(capsys.readouterr().err, "study: row 1 failed: RuntimeError: injected failure; traceback in ",
                         'raise RuntimeError("injected failure")')
    assert log.startswith(str(folder / "one" / "runs"))


def test_a_specimen_that_cannot_be_built_fails_its_rows_with_a_log(tmp_path, monkeypatch):
    monkeypatch.setattr(runner, "specimen_for", _fail)
    path = write(tmp_path / "two.table", "test.friction test scale seed\n0.3 'tiny.json' 0.02 5\n0.4 = = =\n")
    (tmp_path / "tiny.json").write_text(json.dumps(TINY))
    rep = runner.run_study(path, str(tmp_path / "out"), workers=1, max_stage_steps=STEPS,
                           specimens=str(tmp_path / "specimens"), progress=False, log=lambda m: None)
    assert rep.failed == [1, 2]
    for r in rep.results:
        assert r["error"] == "specimen (scale 0.02, seed 5): RuntimeError: injected failure"
        assert runner.failure_line(r) == f"row {r['index']} failed: {r['error']}; traceback in {r['log']}"
        with open(r["log"]) as f:
            assert 'raise RuntimeError("injected failure")' in f.read()


def test_a_broken_cached_specimen_fails_the_rows_in_their_worker_processes(tmp_path, failed_run_log):
    """study.py with two worker processes, whose runs find their specimen file broken: exit status 1,
    one line per row naming its log, no traceback on the terminal."""
    (tmp_path / "specimens").mkdir()
    with open(specimen_path(params.load_study(), 0.02, 3, str(tmp_path / "specimens")), "wb") as f:
        f.write(b"not a specimen")
    (tmp_path / "tiny.json").write_text(json.dumps(TINY))
    path = write(tmp_path / "two.table", "test.friction test scale seed\n0.3 'tiny.json' 0.02 3\n0.4 = = =\n")
    r = run_cli(path, "--out", str(tmp_path / "out"), "--workers", "2", "--specimens", str(tmp_path / "specimens"),
                "--quiet")
    assert r.returncode == 1 and len(r.stderr.splitlines()) == 2, r.stderr
    for i, line in enumerate(sorted(r.stderr.splitlines()), start=1):
        failed_run_log(line, f"study: row {i} failed: InputFileError: ", "not a readable rockfill specimen")


class DyingWorkers:
    """An executor whose worker processes die under every task (as a crashed engine would)."""
    name = "workers that die"

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        pass

    def map_unordered(self, fn, items):
        from concurrent.futures.process import BrokenProcessPool
        for it in items:
            yield it, None, BrokenProcessPool("A process in the process pool was terminated abruptly")


def test_a_worker_that_dies_fails_its_row_with_a_log(folder, spec, tmp_path, monkeypatch):
    monkeypatch.setattr(runner, "executor", lambda *a, **kw: DyingWorkers())
    path = write(tmp_path / "one.table", "test.friction test scale seed\n0.55 '{tiny}' {scale} {seed}\n".format(
        tiny=folder / "tiny.json", **spec))
    rep = runner.run_study(path, str(tmp_path / "out"), workers=2, max_stage_steps=STEPS,
                           specimens=str(folder / "specimens"), progress=False, log=lambda m: None)
    (r,) = rep.results
    assert r["status"] == "failed" and r["error"].startswith("worker: BrokenProcessPool: A process in the")
    with open(r["log"]) as f:
        assert "BrokenProcessPool" in f.read()


def test_identical_rows_run_once(folder, spec):
    path = write(folder / "twice.table", "test.friction test scale seed description\n"
                                         "0.35 'tiny.json' {scale} {seed} a\n0.35 = = = b\n".format(**spec))
    rep = runner.run_study(path, str(folder / "twice"), workers=2, max_stage_steps=STEPS,
                          specimens=str(folder / "specimens"), progress=False, log=lambda m: None)
    a, b = rep.results
    assert rep.ran == [1, 2] and a["key"] == b["key"] and os.listdir(folder / "twice" / "runs") == [a["key"]]
    assert (a["status"], a["line"], a["values"]["description"]) == ("ok", 2, "a") and b["line"] == 3
    assert {k: v for k, v in a.items() if k not in ("index", "line", "values")} == \
        {k: v for k, v in b.items() if k not in ("index", "line", "values")}


# ---------------------------------------------------------------- dask
def _free_port():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _wait_for(predicate, what, timeout=60):
    t = time.time()
    while not predicate():
        if time.time() - t > timeout:
            raise AssertionError(f"timed out waiting for {what}")
        time.sleep(0.3)


@pytest.fixture
def dask_cluster(tmp_path):
    """dask-scheduler and dask-worker (two worker processes, one thread each) on loopback, as
    docs/study.md starts them."""
    pytest.importorskip("distributed")
    exe = {n: shutil.which(n) for n in ("dask-scheduler", "dask-worker")}
    if None in exe.values():
        pytest.skip("dask-scheduler / dask-worker not installed (apt-get install python3-distributed)")
    address = f"tcp://127.0.0.1:{_free_port()}"
    env = dict(os.environ, PYTHONPATH=SCRIPTS)
    procs = [subprocess.Popen([exe["dask-scheduler"], "--host", "127.0.0.1", "--port", address.rsplit(":", 1)[1],
                               "--no-dashboard"], stdout=subprocess.DEVNULL, stderr=open(tmp_path / "sched.log", "w"))]
    procs.append(subprocess.Popen([exe["dask-worker"], address, "--nworkers", "2", "--nthreads", "1", "--no-dashboard",
                                   "--host", "127.0.0.1"], env=env, stdout=subprocess.DEVNULL,
                                  stderr=open(tmp_path / "worker.log", "w")))
    from distributed import Client
    try:
        with Client(address, timeout="30s") as c:
            _wait_for(lambda: len(c.scheduler_info()["workers"]) == 2, "two dask workers")
        yield address
    finally:
        for p in reversed(procs):
            p.terminate()
            try:
                p.wait(20)
            except subprocess.TimeoutExpired:
                p.kill()


@pytest.mark.filterwarnings("ignore:make_current is deprecated:DeprecationWarning")
def test_dask_cluster_gives_the_same_results_table(local, folder, dask_cluster):
    table, _, rows = local
    rep = runner.run_study(table, str(folder / "dask"), scheduler=dask_cluster, max_stage_steps=STEPS,
                          specimens=str(folder / "specimens"), progress=False, log=lambda m: None)
    assert rep.ran == [1, 2, 3, 4] and rep.failed == []
    assert numeric_outputs(folder / "dask" / "results.csv") == rows
    m = json.load(open(folder / "dask" / "runs" / rows[0]["key"] / "manifest.json"))
    assert m["threads"] == 1


# ---------------------------------------------------------------- yade-double-batch
def test_yade_double_batch_runs_the_rows_and_study_gathers_them(folder, spec, tmp_path):
    exe = shutil.which("yade-double-batch")
    if exe is None:
        pytest.skip("yade-double-batch not installed")
    table = write(folder / "yade.table", "test.friction! test scale seed\n0.3 'tiny.json' {scale} {seed}\n"
                                         "0.45 = = =\n".format(**spec))
    out = tmp_path / "yade"
    env = dict(os.environ, ROCKFILL_STUDY_OUT=str(out), ROCKFILL_STUDY_SPECIMENS=str(folder / "specimens"),
               ROCKFILL_STUDY_MAX_STAGE_STEPS=str(STEPS))
    r = subprocess.run([exe, "--disable-pynotify", "--log", str(tmp_path / "line%.log"), table,
                        os.path.join(SCRIPTS, "study_row.py")], env=env, capture_output=True, text=True, timeout=300,
                       cwd=str(tmp_path))
    logs = "".join(open(tmp_path / f"line{n}.log").read() for n in (2, 3) if (tmp_path / f"line{n}.log").exists())
    assert r.returncode == 0 and "FAILED" not in r.stdout, r.stdout + logs
    assert "study_row: " in logs and ": ok (key" in logs
    rep = runner.run_study(table, str(out), workers=1, max_stage_steps=STEPS, specimens=str(folder / "specimens"),
                          progress=False, log=lambda m: None)
    assert rep.ran == [] and rep.skipped == [1, 2]  # the same keys under YADE and python3


def test_study_row_outside_yade_batch_says_how_to_run_it():
    env = {k: v for k, v in os.environ.items() if k != "YADE_BATCH"}
    r = subprocess.run([sys.executable, os.path.join(SCRIPTS, "study_row.py")], env=env, capture_output=True,
                       text=True, timeout=60)
    assert r.returncode == 2 and "yade-double-batch" in r.stderr


# ---------------------------------------------------------------- a table's columns and rows
def test_unknown_column_named_with_a_suggestion(tmp_path):
    t = studytable.read_table(write(tmp_path / "t.table", "# x\ntest.fricton seed\n0.3 1\n"))
    with pytest.raises(InputFileError, match=r"t.table: line 2: column test.fricton: not a study parameter.*did you mean "
                                             r"test.friction"):
        runner.check_columns(t, params.load_study())
    t = studytable.read_table(write(tmp_path / "e.table", "effect.weakening\n0.3\n"))
    with pytest.raises(InputFileError, match="column effect.weakening: .*effect.weakeningLoss"):
        runner.check_columns(t, params.load_study())


@pytest.mark.parametrize("column, value, match", [
    ("seed", "1.5", "column seed: 1.5: must be an integer >= 0"),
    ("seed", "-1", "column seed: -1: must be an integer >= 0"),
    ("scale", "0", "column scale: 0: must be a number > 0"),
    ("scale", "nan", "column scale: nan: must be a number > 0"),
    ("scale", "9" * 400, "column scale: 9{60}: must be a number > 0"),
    ("test", "DU99", "unknown test 'DU99'"),
    ("test", "3", "column test: 3: must be a test name"),
    ("test.friction", "'high'", "test.friction: 'high' is not a finite number"),
    ("test.friction", "inf", "test.friction: inf is not a finite number"),
    ("grains.count", "2.5", "grains.count: 2.5: must be an integer"),
    ("effect.weakeningLoss", "1.5", "weakeningLoss = 1.5: allowed range"),
    ("effect.sideWallFriction", "'x'", "effect sideWallFriction='x'.*not a number"),
])
def test_bad_row_values_fail_that_row_naming_line_and_field(tmp_path, column, value, match):
    path = write(tmp_path / "t.table", f"{column}\n{value}\n")
    t = studytable.read_table(path)
    task = runner.resolve_row(t, t.rows[0], params.load_study(), runner.run_options(tmp_path, STEPS, None))
    assert task["status"] == "failed"
    assert task["error"].startswith(f"{path}: line 2: ")
    assert re.search(match, task["error"]), task["error"]


# ---------------------------------------------------------------- outputs and keys
def test_compression_and_swelling_indices_from_a_curve():
    def row(phase, s, e):
        return {"phase": phase, "sigma_v_kPa": s, "e": e}
    load = [row("loading", s, 1.0 - 0.2 * np.log10(s)) for s in (100, 200, 400, 800)]
    peak = load[-1]["e"]
    unload = [row("unloading", s, peak + 0.05 * (np.log10(800) - np.log10(s))) for s in (400, 100)]
    rows = [row("seating", 5, 0.9)] + load + unload + [row("loading", 900, 0.0)]
    assert runner.compression_index(rows) == pytest.approx(0.2, rel=1e-12)
    assert runner.swelling_index(rows) == pytest.approx(0.05, rel=1e-12)
    assert np.isnan(runner.swelling_index(load)) and np.isnan(runner.compression_index(rows[:2]))


def test_row_key_covers_what_sets_the_result():
    p, pr = params.load_study(), params.load_protocol("DU50.1")
    args = (p, pr, 1, 0.05, {}, 1000, "v1")
    base = runner.row_key(*args)
    assert base == runner.row_key(json.loads(json.dumps(p)), *args[1:])
    changes = {0: params.override(p, ["test.friction=0.4"]), 1: params.load_protocol("DU50.2"), 2: 2, 3: 0.1,
               4: {"weakeningLoss": 0.3}, 5: 2000, 6: "v2"}
    keys = {runner.row_key(*(args[:i] + (v,) + args[i + 1:])) for i, v in changes.items()}
    assert len(keys) == 7 and base not in keys


def test_run_keys_follow_the_engine_sources_not_docs_the_diagnosis_or_the_pages(tmp_path):
    from rockfill.common.manifest import engine_version
    files = {"CMakeLists.txt": "project(x)", "pkg/dem/Law.cpp": "int k = 1;", "scripts/rockfill/protocol/oedometer.py": "A = 1",
             "scripts/rockfill/diagnosis/statistics/fitting.py": "B = 1", "docs/law.md": "# law", "tests/t.py": "C = 1",
             "scripts/rockfill/protocol/run_page.py": "D = 1", "scripts/rockfill/common/plots.py": "E = 1"}
    for rel, text in files.items():
        (tmp_path / rel).parent.mkdir(parents=True, exist_ok=True)
        (tmp_path / rel).write_text(text)
    v0 = engine_version(str(tmp_path))
    for rel in ("scripts/rockfill/diagnosis/statistics/fitting.py", "docs/law.md", "tests/t.py",
                "scripts/rockfill/protocol/run_page.py", "scripts/rockfill/common/plots.py"):
        (tmp_path / rel).write_text("changed")
    assert engine_version(str(tmp_path)) == v0
    for rel in ("pkg/dem/Law.cpp", "scripts/rockfill/protocol/oedometer.py", "CMakeLists.txt"):
        (tmp_path / rel).write_text(files[rel] + " changed")
        v1 = engine_version(str(tmp_path))
        assert v1 != v0, rel
        v0 = v1
