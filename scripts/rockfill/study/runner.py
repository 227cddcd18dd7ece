"""Parametric studies (docs/study.md). Each row of a table (rockfill.study.table) is one oedometer
run in its own folder <out>/runs/<key>/, the key a hash of everything that sets the run's result.
The rows run on a local process pool or a dask.distributed cluster; a rerun skips the finished
rows; one results table (results.csv) and a summary plot (summary.png) are gathered."""
from __future__ import annotations

import concurrent.futures
import contextlib
import csv
import difflib
import hashlib
import json
import math
import multiprocessing
import os
import shutil
import time
import traceback
from dataclasses import dataclass
from typing import Callable, Iterable, Iterator, Mapping, Sequence

import numpy as np

import rockfill as rf

from rockfill.protocol import oedometer
from rockfill.inputs import params
from rockfill.common import atomic, csv_table, manifest
from rockfill.common.progress import Progress
from rockfill.study import study_page, table as studytable
from rockfill.common.atomic import atomic_write_text
from rockfill.inputs.params import InputFileError
from rockfill.specimen.cache import preparation_bond_stiffness, specimen_for, specimen_path
from rockfill.study.table import Row, Table, is_note

DEFAULTS = {"test": "DU50.1", "seed": 1, "scale": 0.05}
EFFECT = "effect."
OUTPUTS = ("e0", "e_final", "Cc", "Cs", "broken_bonds", "unconverged_stages", "run_seconds", "status", "error")
MAX_STAGE_STEPS = 2_000_000
DASK_HINT = "do the dask workers have this checkout's scripts/ folder on PYTHONPATH? (docs/study.md)"
SUMMARY_PNG = "summary.png"
RUN_LOG = "run.log"  # in a row's folder: the run's messages, and the traceback of a failure


# ---------------------------------------------------------------- columns
def _leaf_names(p, prefix=""):
    for k, v in p.items():
        if isinstance(v, dict):
            yield from _leaf_names(v, prefix + k + ".")
        else:
            yield prefix + k


def _known(p, column):
    if column.startswith(EFFECT):
        return column[len(EFFECT):] in rf.EFFECT_PARAMETERS
    return column in DEFAULTS or params.has_parameter(p, column)


def check_columns(table: Table, p: dict) -> None:
    """Every column is a note, a special column (test, seed, scale, effect.NAME) or a parameter."""
    where = f"{table.path}: line {table.header_line}" if table.header_line else f"{table.path}: parameters"
    for col in table.columns:
        if is_note(col) or _known(p, col):
            continue
        names = list(_leaf_names(p)) + list(DEFAULTS) + [EFFECT + e for e in rf.EFFECT_PARAMETERS]
        near = difflib.get_close_matches(col, names, n=3)
        bang = " (with a 'description' column a trailing '!' stays in the name, as in YADE)" if col.endswith("!") else ""
        raise InputFileError(f"{where}: column {col}: not a study parameter, test, seed, scale or effect.NAME"
                             + (f" (did you mean {', '.join(near)}?)" if near else "") + bang)


def parameter_columns(table: Table) -> list[str]:
    return [c for c in table.columns if not is_note(c) and c not in DEFAULTS and not c.startswith(EFFECT)]


# ---------------------------------------------------------------- rows to tasks
def _special(table, row):
    v = dict(DEFAULTS, **{k: row.values[k] for k in DEFAULTS if k in row.values})
    seed, scale, test = v["seed"], v["scale"], v["test"]
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise InputFileError(f"column seed: {seed!r:.60}: must be an integer >= 0")
    if not (params.finite_number(scale) and scale > 0):
        raise InputFileError(f"column scale: {scale!r:.60}: must be a number > 0 (1 = the study's box)")
    if not isinstance(test, str):
        raise InputFileError(f"column test: {test!r:.60}: must be a test name or a protocol file")
    beside = os.path.join(os.path.dirname(os.path.abspath(table.path)), test)
    return seed, float(scale), params.load_protocol(beside if os.path.isfile(beside) else test)


def _effects(row):
    effects = params.parse_effects([f"{c[len(EFFECT):]}={v}" for c, v in row.values.items() if c.startswith(EFFECT)])
    rf.Scene().setEffect(**effects)  # the engine's range checks, before any run
    return effects


def _hash(obj):
    return hashlib.sha256(json.dumps(obj, sort_keys=True, default=repr).encode()).hexdigest()[:16]


def row_key(p: dict, protocol: dict, seed: int, scale: float, effects: dict, max_stage_steps: int,
            code_version: str) -> str:
    """The run's identity: parameters after overrides, protocol, seed, scale, effects, the step cap
    and the code version (runio.engine_version: the engine's sources, not the git commit)."""
    return _hash({"parameters": p, "protocol": protocol, "seed": seed, "scale": scale, "effects": effects,
                  "max_stage_steps": max_stage_steps, "code_version": code_version})


def resolve_row(table: Table, row: Row, base: dict, options: dict) -> dict:
    """The task for one row (all a worker needs, and the key), or a failed task naming the
    file, line and field."""
    task = {"index": row.index, "line": row.line, "values": row.values, "threads": options["threads"]}
    try:
        seed, scale, protocol = _special(table, row)
        effects = _effects(row)
        p = params.override(base, [f"{c}={json.dumps(row.values[c])}" for c in parameter_columns(table)])
    except (InputFileError, ValueError) as e:
        key = _hash({"row": row.values, "code_version": options["code_version"]})
        return dict(task, key=key, status="failed", error=f"{table.where(row)}: {e}")
    key = row_key(p, protocol, seed, scale, effects, options["max_stage_steps"], options["code_version"])
    return dict(task, key=key, status="pending", error=None, p=p, protocol=protocol, seed=seed, scale=scale,
                effects=effects, max_stage_steps=options["max_stage_steps"], specimens=options["specimens"],
                rundir=os.path.join(options["out"], "runs", key))


# ---------------------------------------------------------------- a run's outputs
def _branch(rows, phase, with_start):
    """The first run of consecutive rows in `phase`, with the row before it if with_start."""
    first = next((i for i, r in enumerate(rows) if r["phase"] == phase), None)
    if first is None:
        return []
    last = first
    while last + 1 < len(rows) and rows[last + 1]["phase"] == phase:
        last += 1
    return rows[(first - 1 if with_start and first > 0 else first):last + 1]


def log_slope(rows: Sequence[Mapping]) -> float:
    """-de/dlog10(sigma_v), least squares over the rows with sigma_v > 0 (NaN with fewer than two
    distinct stresses)."""
    pts = [(math.log10(r["sigma_v_kPa"]), r["e"]) for r in rows if r["sigma_v_kPa"] > 0]
    x = np.array([q[0] for q in pts])
    y = np.array([q[1] for q in pts])
    if len(set(x)) < 2:
        return math.nan
    return float(-np.sum((x - x.mean()) * (y - y.mean())) / np.sum((x - x.mean()) ** 2))


def compression_index(rows: Sequence[Mapping]) -> float:
    """Cc: over the stage ends of the first loading branch (seating excluded)."""
    return log_slope(_branch(rows, "loading", with_start=False))


def swelling_index(rows: Sequence[Mapping]) -> float:
    """Cs: over the first unloading branch and the stage end it starts from (the peak)."""
    return log_slope(_branch(rows, "unloading", with_start=True))


def _manifest(rundir):
    try:
        with open(os.path.join(rundir, "manifest.json")) as f:
            return json.load(f)
    except (OSError, ValueError):
        return None


def run_outputs(rundir: str) -> dict:
    """The row's outputs, from its curve.csv and manifest.json (so a resumed row reads the same)."""
    rows = csv_table.read_table(os.path.join(rundir, "curve.csv")).rows()
    return {"e0": rows[0]["e"], "e_final": rows[-1]["e"], "Cc": compression_index(rows), "Cs": swelling_index(rows),
            "broken_bonds": int(rows[-1]["broken_bonds"]),
            "unconverged_stages": sum(1 for r in rows if r["converged"] == 0),
            "run_seconds": (_manifest(rundir) or {}).get("run_seconds")}


def finished(task: dict) -> bool:
    """The row's folder holds a finished run of the same key."""
    m = _manifest(task["rundir"])
    return (m is not None and m.get("status") == "finished" and (m.get("study") or {}).get("key") == task["key"]
            and os.path.isfile(os.path.join(task["rundir"], "curve.csv")))


def _result(task, **kw):
    """A row's result: its outputs, status and error, and `log`, the log file that holds the
    traceback of a failed run, specimen build or worker (None otherwise; not a column of results.csv)."""
    r = {"index": task["index"], "line": task["line"], "key": task["key"], "values": task["values"], "log": None}
    r.update({o: None for o in OUTPUTS})
    r.update(kw)
    return r


# ---------------------------------------------------------------- worker side
def _stamp(task):
    """Add the study's key and row to the run's manifest: what a rerun checks."""
    m = _manifest(task["rundir"])
    m["study"] = {"key": task["key"], "index": task["index"], "line": task["line"], "row": task["values"]}
    atomic_write_text(os.path.join(task["rundir"], "manifest.json"), json.dumps(m, indent=2, sort_keys=True) + "\n")


def _preparation_kb(task):
    """A row's specimen is prepared with its test's bond stiffness (specimen_cache)."""
    return preparation_bond_stiffness(task["p"], task["protocol"]["name"])


def run_log(task: dict) -> str:
    """The log file of a row's run (in its folder)."""
    return os.path.join(task["rundir"], RUN_LOG)


def log_failure(task: dict, text: str) -> str | None:
    """Append a failure's traceback to the row's log (the folder is made if the run never started);
    returns the log's path, or None where it cannot be written (the error then says all there is)."""
    try:
        os.makedirs(task["rundir"], exist_ok=True)
        with open(run_log(task), "a") as f:
            f.write(f"row {task['index']} (key {task['key']}) failed:\n{text}")
        return run_log(task)
    except OSError:
        return None


def _run(task):
    rundir = task["rundir"]
    shutil.rmtree(rundir, ignore_errors=True)
    os.makedirs(rundir)
    with open(run_log(task), "w") as logf, contextlib.redirect_stderr(logf):
        def log(m):
            print(m, file=logf, flush=True)
        spec, spath = specimen_for(task["p"], task["scale"], task["seed"], task["specimens"], log,
                                   bond_stiffness=_preparation_kb(task))
        oedometer.run(spec, task["p"], task["protocol"], rundir, effects=task["effects"],
                      max_stage_steps=task["max_stage_steps"], progress=False, specimen_path=spath, seed=task["seed"],
                      log=log)
    _stamp(task)
    return _result(task, status="ok", **run_outputs(rundir))


def run_row(task: dict) -> dict:
    """Run one pending row (in a worker). Never raises: a failure comes back as status 'failed'
    with the error and the log that holds its traceback, and the other rows go on."""
    t0 = time.perf_counter()
    try:
        rf.setNumThreads(task["threads"])
        return _run(task)
    except Exception as e:  # noqa: BLE001 - any failure of one run is that row's result
        return _result(task, status="failed", error=f"{type(e).__name__}: {e}", run_seconds=time.perf_counter() - t0,
                       log=log_failure(task, traceback.format_exc()))


def build_specimen(task: dict) -> tuple[str, str] | None:
    """Build (or find) the cached specimen of a row (in a worker): None, or (error message,
    traceback) if it failed."""
    try:
        rf.setNumThreads(task["threads"])
        specimen_for(task["p"], task["scale"], task["seed"], task["specimens"], lambda m: None,
                     bond_stiffness=_preparation_kb(task))
        return None
    except Exception as e:  # noqa: BLE001 - reported on the rows that need this specimen
        error = f"specimen (scale {task['scale']:g}, seed {task['seed']}): {type(e).__name__}: {e}"
        return error, traceback.format_exc()


# ---------------------------------------------------------------- where the rows run
def _outcome(future):
    try:
        return future.result(), None
    except Exception as e:  # noqa: BLE001 - a worker that died or could not run the function
        return None, e


class InProcess:
    """Rows one after another in this process (--workers 1)."""
    name = "this process"

    def __enter__(self):
        self.threads = rf.numThreads()
        return self

    def __exit__(self, *exc):
        rf.setNumThreads(self.threads)

    def map_unordered(self, fn: Callable, items: Iterable) -> Iterator[tuple]:
        for it in items:
            yield it, fn(it), None


class LocalPool:
    """A pool of spawned worker processes, one engine thread each."""

    def __init__(self, workers: int) -> None:
        self.name = f"{workers} local worker processes"
        self.pool = concurrent.futures.ProcessPoolExecutor(workers, mp_context=multiprocessing.get_context("spawn"))

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.pool.shutdown(cancel_futures=True)

    def map_unordered(self, fn: Callable, items: Iterable) -> Iterator[tuple]:
        futures = {self.pool.submit(fn, it): it for it in items}
        for f in concurrent.futures.as_completed(futures):
            yield (futures[f],) + _outcome(f)


class DaskCluster:
    """The workers of a running dask.distributed scheduler (docs/study.md)."""

    def __init__(self, address: str) -> None:
        from distributed import Client
        self.name = f"the dask cluster at {address}"
        try:
            self.client = Client(address, timeout="30s")
        except OSError as e:
            raise InputFileError(f"--scheduler {address}: cannot reach the dask scheduler ({e})") from None

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.client.close()

    def map_unordered(self, fn: Callable, items: Iterable) -> Iterator[tuple]:
        from distributed import as_completed
        futures = [self.client.submit(fn, it, pure=False) for it in items]
        owner = {f.key: it for f, it in zip(futures, items)}
        for f in as_completed(futures):
            yield (owner[f.key],) + _outcome(f)


def executor(workers: int | None = None, scheduler: str | None = None,
             rows: int | None = None) -> InProcess | LocalPool | DaskCluster:
    """Where `rows` rows run: the dask cluster, else min(workers, rows) local processes (default
    one per CPU), else this process."""
    if scheduler:
        return DaskCluster(scheduler)
    n = min(workers or os.cpu_count() or 1, rows or 1 << 30)
    return InProcess() if n <= 1 else LocalPool(n)


# ---------------------------------------------------------------- the results table
def result_columns(table: Table) -> list[str]:
    return (["index", "key", "line"] + list(table.columns) + [d for d in DEFAULTS if d not in table.columns]
            + list(OUTPUTS))


def result_row(result: dict) -> dict:
    """A row's line of results.csv by column: the defaults, its values, its outputs."""
    row = dict(DEFAULTS)
    row.update(result["values"])
    row.update({k: result[k] for k in ("index", "key", "line") + OUTPUTS})
    return row


def write_results(table: Table, results: Iterable[dict], path: str) -> None:
    cols = result_columns(table)
    rows = [[result_row(r).get(c) for c in cols] for r in sorted(results, key=lambda r: r["index"])]
    csv_table.write_table(path, cols, rows, digits=None)


def read_results(path: str) -> list[dict[str, str]]:
    """results.csv as a list of dicts of strings (csv module: no float reparsing)."""
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def _numeric(v):
    return isinstance(v, (int, float)) and not isinstance(v, bool)


def swept_columns(table: Table, results: Sequence[dict]) -> list[str]:
    ok = [r for r in results if r["status"] == "ok"]
    cols = [c for c in table.columns if not is_note(c)]
    return [c for c in cols if all(_numeric(r["values"].get(c)) for r in ok) and len({r["values"].get(c) for r in ok}) > 1]


def summary_plot(table: Table, results: Sequence[dict], path: str) -> None:
    """Each swept parameter against the final void ratio and the broken bonds (ok rows)."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    ok = sorted((r for r in results if r["status"] == "ok"), key=lambda r: r["index"])
    swept = swept_columns(table, results) or [None]
    fig, axes = plt.subplots(2, len(swept), figsize=(4 * len(swept), 6.5), squeeze=False)
    for j, col in enumerate(swept):
        x = [r["values"][col] if col else r["index"] for r in ok]
        for i, (out, label) in enumerate((("e_final", "final void ratio e"), ("broken_bonds", "broken bonds"))):
            ax = axes[i, j]
            ax.plot(x, [r[out] for r in ok], "o")
            ax.set_xlabel(col or "row")
            if x and min(x) > 0 and max(x) > 100 * min(x):
                ax.set_xscale("log")
            ax.set_ylabel(label)
            ax.grid(alpha=0.3)
    fig.suptitle(f"{os.path.basename(table.path)}: {len(ok)} of {len(results)} rows ok")
    fig.tight_layout()
    atomic.atomic_savefig(fig, path, dpi=100)
    plt.close(fig)


# ---------------------------------------------------------------- the study
@dataclass
class Report:
    results: list     # one dict per row, in table order
    ran: list         # indices of the rows run now
    skipped: list     # indices of the rows finished earlier
    out: str

    @property
    def failed(self) -> list[int]:
        return [r["index"] for r in self.results if r["status"] != "ok"]


def run_options(out: str, max_stage_steps: int, specimens: str | None, threads: int = 1) -> dict:
    """What resolve_row needs besides the table: the study folder, the step cap, the specimen cache,
    the engine threads per run and the code version (of the run keys)."""
    return {"out": os.path.abspath(out), "max_stage_steps": int(max_stage_steps), "threads": threads,
            "specimens": os.path.abspath(specimens or os.path.join("out", "specimens")),
            "code_version": manifest.engine_version()}


def initial_result(task: dict) -> dict:
    """A failed task's result, a finished row's result read from its folder, or 'pending'."""
    if task["status"] == "failed":
        return _result(task, status="failed", error=task["error"])
    if finished(task):
        try:
            return _result(task, status="ok", **run_outputs(task["rundir"]))
        except (OSError, ValueError, KeyError, IndexError):
            pass  # an unreadable curve: run the row again
    return _result(task, status="pending")


def _record(results, group, res):
    """One run's result for every row of its key (identical rows run once)."""
    for t in group:
        results[t["index"]] = dict(res, index=t["index"], line=t["line"], values=t["values"])


def _prebuild(ex, tasks, results, groups):
    """Build each missing specimen once, before the rows that share it run; a failed build fails
    its rows. Returns the tasks still to run."""
    by_path = {}
    for t in tasks:
        by_path.setdefault(specimen_path(t["p"], t["scale"], t["seed"], t["specimens"], _preparation_kb(t)), []).append(t)
    missing = [ts[0] for path, ts in by_path.items() if not os.path.exists(path)]
    broken = set()
    for t, failure, exc in ex.map_unordered(build_specimen, missing):
        if exc is not None:
            failure = f"specimen: {_worker_error(exc)}", _traceback_of(exc)
        if failure:
            err, text = failure
            path = specimen_path(t["p"], t["scale"], t["seed"], t["specimens"], _preparation_kb(t))
            broken.add(path)
            for u in by_path[path]:
                _record(results, groups[u["key"]], _result(u, status="failed", error=err, log=log_failure(u, text)))
    return [t for path, ts in by_path.items() if path not in broken for t in ts]


def _worker_error(exc):
    hint = f"; {DASK_HINT}" if isinstance(exc, ImportError) else ""
    return f"worker: {type(exc).__name__}: {exc}{hint}"


def _traceback_of(exc):
    return "".join(traceback.format_exception(type(exc), exc, exc.__traceback__))


def _worker_failure(task, exc):
    """The result of a row whose worker died or could not run it (the run's own failures come back
    from run_row); the exception goes to the row's log."""
    return _result(task, status="failed", error=_worker_error(exc), log=log_failure(task, _traceback_of(exc)))


def failure_line(result: Mapping) -> str:
    """One line on a failed row: which row, the error, and the log that holds the traceback."""
    log = f"; traceback in {result['log']}" if result.get("log") else ""
    return f"row {result['index']} failed: {result['error']}{log}"


def _run_pending(ex, groups, results, save, progress):
    """Run one row per key (after the specimens they need), saving the results after each."""
    bar = Progress(len(groups), "study", force=progress)
    todo = _prebuild(ex, [g[0] for g in groups.values()], results, groups)
    for n, (task, res, exc) in enumerate(ex.map_unordered(run_row, todo), start=len(groups) - len(todo) + 1):
        _record(results, groups[task["key"]], res or _worker_failure(task, exc))
        save()
        bar.update(n, f"row {task['index']} {results[task['index']]['status']}")
    bar.close()


def run_study(source: str | os.PathLike | Table, out: str, base: dict | None = None, workers: int | None = None,
              scheduler: str | None = None, max_stage_steps: int = MAX_STAGE_STEPS, specimens: str | None = None,
              progress: bool = True, log: Callable[[str], object] = print) -> Report:
    """Run every row of a table or sweep (a path or a studytable.Table) that is not finished yet;
    write <out>/results.csv (after each row), <out>/summary.png and the page <out>/index.html.
    Returns a Report."""
    table = studytable.load(source) if isinstance(source, (str, os.PathLike)) else source
    base = params.load_study() if base is None else base
    check_columns(table, base)
    options = run_options(out, max_stage_steps, specimens)
    tasks = [resolve_row(table, r, base, options) for r in table.rows]
    results = {t["index"]: initial_result(t) for t in tasks}
    pending = [t for t in tasks if results[t["index"]]["status"] == "pending"]
    report = Report([], [t["index"] for t in pending], [i for i, r in results.items() if r["status"] == "ok"],
                    options["out"])
    path = os.path.join(options["out"], "results.csv")
    write_results(table, results.values(), path)
    if pending:
        groups = {}
        for t in pending:
            groups.setdefault(t["key"], []).append(t)
        with executor(workers, scheduler, len(groups)) as ex:
            log(f"study: {len(tasks)} rows: {len(report.skipped)} finished earlier, {len(pending)} to run on {ex.name}")
            _run_pending(ex, groups, results, lambda: write_results(table, results.values(), path), progress)
    report.results = [results[i] for i in sorted(results)]
    summary_plot(table, report.results, os.path.join(options["out"], SUMMARY_PNG))
    ordered = sorted(report.results, key=lambda r: r["index"])
    study_page.write_study_page(study_page.title_of(options["out"]), result_columns(table),
                                [result_row(r) for r in ordered], [r["log"] for r in ordered], SUMMARY_PNG,
                                options["out"])
    return report


def _same_reading(table, row, host_values):
    """The host's reading of the row (YADE evaluates each value) agrees with this reader's."""
    for col in table.columns:
        if is_note(col):
            continue
        mine, theirs = row.values[col], host_values.get(col)
        if type(mine) is not type(theirs) or mine != theirs:
            raise InputFileError(f"{table.where(row)}: column {col}: YADE reads {theirs!r}, this reader {mine!r} "
                                 f"(quote strings, e.g. 'DU50.1', so that both agree)")


def run_line(source: str, line: int, out: str, base: dict | None = None, max_stage_steps: int = MAX_STAGE_STEPS,
             specimens: str | None = None, threads: int = 1, host_values: dict | None = None) -> dict:
    """Run the row at `line` of a table here (a yade-batch job), unless finished; its result.
    host_values: the row as the host read it, checked against this reader's."""
    table = studytable.read_table(source)
    row = next((r for r in table.rows if r.line == line), None)
    if row is None:
        raise InputFileError(f"{source}: line {line}: not a row of the table")
    if host_values is not None:
        _same_reading(table, row, host_values)
    base = params.load_study() if base is None else base
    check_columns(table, base)
    task = resolve_row(table, row, base, run_options(out, max_stage_steps, specimens, threads))
    res = initial_result(task)
    return run_row(task) if res["status"] == "pending" else res
