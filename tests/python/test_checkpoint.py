"""Checkpoint and restart of oedometer runs, and the stability guard (docs/checkpoint.md): a run
killed (SIGKILL) or stopped (SIGTERM) mid-way and resumed ends bit-identical to the run that
was never interrupted; damaged checkpoints are refused; an unstable run stops with a diagnostic
and leaves the last good checkpoint intact."""
import json
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

import rockfill as rf
from rockfill.engines import rockfill_engine
from rockfill.protocol import checkpoint, oedometer
from rockfill.inputs import params
from rockfill.specimen import builder

REPO = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
STAGES = [{"phase": "loading", "stress": 50e3}, {"phase": "wetting", "relative_humidity": 1.0},
          {"phase": "unloading", "stress": 20e3}]
MAX_STAGE_STEPS = 60000
EVERY = 4000


@pytest.fixture(scope="module")
def tiny(tmp_path_factory):
    """A tiny specimen (scale 0.03: 10 grains, 190 sub-disks) and a short protocol file."""
    d = tmp_path_factory.mktemp("tiny")
    p = params.load_study()
    builder.build(p, scale=0.03, seed=1).save(str(d / "spec.npz"))
    proto = {"format": "rockfill-protocol/1", "name": "tiny", "initial": {"relative_humidity": 0.5, "stress": 5e3},
             "stages": STAGES}
    (d / "tiny.json").write_text(json.dumps(proto))
    return p, str(d / "spec.npz"), str(d / "tiny.json")


def cli(tiny, out, *extra):
    _, spec, proto = tiny
    return [sys.executable, os.path.join(REPO, "scripts", "oedometer.py"), "--specimen", spec, "--test", proto,
            "--out", str(out), "--threads", "1", "--max-stage-steps", str(MAX_STAGE_STEPS), "--snapshots", "2",
            "--checkpoint-every", str(EVERY), "--quiet", *extra]


def run_cli(args):
    return subprocess.run(args, capture_output=True, text=True, timeout=300)


@pytest.fixture(scope="module")
def reference(tiny, tmp_path_factory):
    out = tmp_path_factory.mktemp("reference")
    r = run_cli(cli(tiny, out))
    assert r.returncode == 0, r.stderr
    return out


def interrupt(tiny, out, sig):
    """Start a run and send `sig` once seating has ended and a checkpoint exists (mid-run)."""
    proc = subprocess.Popen(cli(tiny, out), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    curve, ck = out / "curve.csv", out / checkpoint.FILENAME
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and proc.poll() is None:
        if ck.exists() and curve.exists() and len(curve.read_text().splitlines()) >= 2:
            break
        time.sleep(0.005)
    proc.send_signal(sig)
    _, err = proc.communicate(timeout=120)
    assert json.load(open(out / "manifest.json"))["status"] == "running", "the run ended before the signal"
    return proc.returncode, err


def scene_arrays(path):
    S = rf.Scene.loadCheckpoint(str(path))
    c, b = S.contacts(all=True), S.bonds()
    return {"positions": S.bodyPositions(), "orientations": S.bodyOrientations(), "velocities": S.bodyVelocities(),
            "omega": S.bodyAngularVelocities(), "contact_fn": c["fn"], "contact_fs": c["fs"], "bond_fn": b["fn"],
            "bond_fs": b["fs"], "bond_moment": b["moment"], "bond_intact": b["intact"], "iter": np.array([S.iter])}


def assert_same_run_files(a, b, files):
    for f in files:
        assert (a / f).read_bytes() == (b / f).read_bytes(), f
    # The final checkpoints hold the whole state: equal files, equal runs.
    assert (a / checkpoint.FILENAME).read_bytes() == (b / checkpoint.FILENAME).read_bytes()


def assert_same_run(a, b):
    assert_same_run_files(a, b, ("curve.csv", "breaks.csv", "grain_sizes.csv", "packing.csv", "strong_network.csv",
                                 "forcechains/stage_02.csv"))
    x, y = scene_arrays(a / checkpoint.FILENAME), scene_arrays(b / checkpoint.FILENAME)
    for k in x:
        assert np.array_equal(x[k], y[k]), k


@pytest.mark.parametrize("sig", [signal.SIGKILL, signal.SIGTERM], ids=["SIGKILL", "SIGTERM"])
def test_interrupted_run_resumes_bit_identically(tiny, reference, tmp_path, sig):
    out = tmp_path / "run"
    code, err = interrupt(tiny, out, sig)
    if sig == signal.SIGKILL:
        assert code == -signal.SIGKILL
    else:  # the run saves a checkpoint at the next chunk and stops
        assert code == 128 + signal.SIGTERM, err
        assert "checkpoint saved" in err and "--resume" in err
    r = run_cli(cli(tiny, out, "--resume"))
    assert r.returncode == 0, r.stderr
    m = json.load(open(out / "manifest.json"))
    assert m["status"] == "finished" and m["checkpoints"]["saved"] >= 1
    assert_same_run(reference, out)


class Interrupt(Exception):
    pass


def test_resume_inside_an_e2_hold(tiny, tmp_path, monkeypatch):
    """With stress corrosion on, a stage's hold is a series of lab-time increments, each with its
    equilibrium: a run interrupted inside one of them resumes there (each increment's lab time
    advanced once) and ends bit-identical."""
    p, spec_path, _ = tiny
    spec = builder.load(spec_path)
    pr = params.validate_protocol({"format": "rockfill-protocol/1", "name": "e2", "initial": {"relative_humidity": 0.5,
                                   "stress": 5e3}, "stages": [{"phase": "loading", "stress": 50e3, "hours": 1}]})
    kw = dict(effects={"corrosionRate": 1e-6}, progress=False, snapshot_stages=[], log=lambda m: None,
              max_stage_steps=20000, checkpoint_every_steps=3000)
    rf.setNumThreads(1)
    ref = oedometer.run(spec, p, pr, str(tmp_path / "ref"), **kw)
    chunk = checkpoint.RunCheckpoints._chunk

    saved_in_hold = []

    def interrupted(self, steps, held):
        # Stop one chunk after a checkpoint saved inside the hold (from its second increment on),
        # so the resumed run has steps of that increment to redo.
        chunk(self, steps, held)
        if self.stage != 1 or len(self.results) < 2 or self.hold_start is None:
            return
        if self.S.iter == self._last_iter:
            saved_in_hold.append(self.S.iter)
        elif saved_in_hold:
            raise Interrupt()
    monkeypatch.setattr(checkpoint.RunCheckpoints, "_chunk", interrupted)
    with pytest.raises(Interrupt):
        oedometer.run(spec, p, pr, str(tmp_path / "res"), **kw)
    at = checkpoint.runner_state(tmp_path / "res" / checkpoint.FILENAME)["position"]
    assert at["stage"] == 1 and len(at["results"]) >= 2 and at["hold_start"] is not None  # inside the hold
    monkeypatch.setattr(checkpoint.RunCheckpoints, "_chunk", chunk)
    rows = oedometer.run(spec, p, pr, str(tmp_path / "res"), resume=True, **kw)
    assert rows == ref and rows[1]["lab_time_s"] == pytest.approx(3600.0)
    assert_same_run_files(tmp_path / "ref", tmp_path / "res", ("curve.csv", "breaks.csv"))


def test_resume_refuses_other_settings_and_missing_checkpoint(tiny, reference, tmp_path):
    out = tmp_path / "copy"
    out.mkdir()
    (out / checkpoint.FILENAME).write_bytes((reference / checkpoint.FILENAME).read_bytes())
    args = cli(tiny, out, "--resume")
    args[args.index("--max-stage-steps") + 1] = "50000"
    r = run_cli(args)
    assert r.returncode == 2 and "another max_stage_steps" in r.stderr
    r = run_cli(cli(tiny, tmp_path / "empty", "--resume"))
    assert r.returncode == 2 and "no checkpoint to resume from" in r.stderr


def test_damaged_checkpoints_refused_naming_the_file(reference, tmp_path):
    good = (reference / checkpoint.FILENAME).read_bytes()
    S = rf.Scene.loadCheckpoint(str(reference / checkpoint.FILENAME))
    before = S.bodyPositions()
    for name, data, match in (("cut", good[: len(good) // 2], "truncated"),
                              ("flip", good[:100] + bytes([good[100] ^ 1]) + good[101:], "checksum mismatch"),
                              ("v9", good[:8] + bytes([9]) + good[9:], "format version 9"),
                              ("text", b"not a checkpoint at all" * 3, "not a rockfill checkpoint")):
        f = tmp_path / f"{name}.rfck"
        f.write_bytes(data)
        with pytest.raises(ValueError, match=match) as e:
            S.restoreCheckpoint(str(f))
        assert str(f) in str(e.value)
        with pytest.raises(ValueError, match=match):
            rf.Scene.loadCheckpoint(str(f))
    assert np.array_equal(S.bodyPositions(), before)  # a refused restore changes nothing


def test_unstable_run_stops_and_keeps_the_last_good_checkpoint(tiny, tmp_path, monkeypatch):
    """dt forced to 3x critical (the unsafe path) in stage 2: the guard stops the run with a
    diagnostic; the checkpoint from before is intact and a resume from it finishes the run."""
    p, spec_path, proto_path = tiny
    spec, pr = builder.load(spec_path), params.load_protocol(proto_path)
    orig = rockfill_engine.RockfillOedometer.equilibrate

    def sabotage(self, target):
        if self.S.stage == 2:
            S = self.S
            S.engines = [e for e in S.engines if e.className != "GlobalStiffnessTimeStepper"]
            S.engines[-1].interval = 10
            S.setDtUnchecked(3 * S.criticalDt())
        return orig(self, target)
    monkeypatch.setattr(rockfill_engine.RockfillOedometer, "equilibrate", sabotage)
    out = tmp_path / "unstable"
    rf.setNumThreads(1)
    with pytest.raises(rf.StabilityError) as e:
        oedometer.run(spec, p, pr, str(out), progress=False, snapshot_stages=[], log=lambda m: None,
                      max_stage_steps=MAX_STAGE_STEPS, checkpoint_every_steps=EVERY)
    err = e.value
    assert isinstance(err, RuntimeError)
    assert f"at step {err.step}" in str(err) and err.criterion in str(err) and err.bodies
    assert f"body {err.bodies[0]} " in str(err)
    # The last good checkpoint: before the failure, in stage 1, and it loads and checks clean.
    ck = out / checkpoint.FILENAME
    S = rf.Scene.loadCheckpoint(str(ck))
    assert S.iter <= err.step
    S.checkStability()
    monkeypatch.setattr(rockfill_engine.RockfillOedometer, "equilibrate", orig)
    rows = oedometer.run(spec, p, pr, str(out), progress=False, snapshot_stages=[], log=lambda m: None,
                         max_stage_steps=MAX_STAGE_STEPS, checkpoint_every_steps=EVERY, resume=True)
    assert [r["stage"] for r in rows] == [0, 1, 2, 3]


def test_guard_is_on_in_the_runner_and_its_settings_are_checked(tiny):
    p, spec_path, _ = tiny
    oed = rockfill_engine.RockfillOedometer(builder.load(spec_path), p)
    assert oed.S.engines[-1].className == "StabilityGuard"
    g = rf.StabilityGuard(interval=50, maxOverlap=0.4)
    assert (g.interval, g.maxOverlap) == (50, 0.4)
    with pytest.raises(ValueError, match="StabilityGuard.interval"):
        g.interval = 0
    assert g.interval == 50
    assert issubclass(rf.StabilityError, RuntimeError)
