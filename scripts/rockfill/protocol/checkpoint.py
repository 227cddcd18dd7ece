"""Checkpoint and restart of an oedometer run (docs/checkpoint.md).

The engine saves the scene's whole state (Scene.saveCheckpoint: a versioned, checksummed binary
file, replaced atomically); this module stores the runner's own state with it, as the file's
application data (JSON): where the run is (the stage, the equilibrium call within the stage and
the servo-then-hold state of that call), what it has produced (curve, grain-size and
strong-network rows), h0, e0 (both void ratios), bonds0, and what identifies the run, so that a resume with other
settings is refused. Checkpoints are taken between chunks of servo_then_hold, every N steps or M
seconds, and only of a state that passes the stability checks: the file under the final name
is always the last good state.

    rows = oedometer.run(spec, p, protocol, out, checkpoint_every_steps=50000)  # out/checkpoint.rfck
    rows = oedometer.run(spec, p, protocol, out, resume=True)                    # continues from it

The driver (rockfill.protocol.driver) asks the engine for its positions
(EngineAdapter.attach_checkpoints): our engine's are RunCheckpoints, the stock-YADE reference's
NoCheckpoints.

The runner's Python side is deterministic between chunks, so a resumed run repeats exactly what
the uninterrupted one did: it ends bit-identical (same binary; positions do not depend on the
thread count, docs/engine.md).
"""
import json
import os
import signal
import time

import rockfill as rf

FORMAT = "rockfill-run-checkpoint/2"  # 2: the envelope e0
FILENAME = "checkpoint.rfck"
FINISHED = "finished"

_stop_request = {"signal": None}


class Stopped(Exception):
    """A run stopped by a signal (stop_on_signals) right after saving a checkpoint."""

    def __init__(self, signum, path, step):
        super().__init__(f"stopped by signal {signal.Signals(signum).name} at step {step}; checkpoint saved to {path}")
        self.signum, self.path, self.step = signum, path, step


def stop_on_signals(signals=(signal.SIGTERM,)):
    """Make these signals stop a run at its next chunk boundary, after a checkpoint, with Stopped
    (a script's choice, not the library's: scripts/oedometer.py calls it). Returns the previous
    handlers."""
    def request(signum, frame):
        _stop_request["signal"] = signum
    return {s: signal.signal(s, request) for s in signals}


def checkpoint_path(outdir):
    return os.path.join(outdir, FILENAME)


def runner_state(path):
    """The runner's state stored in a checkpoint (position, curve rows...), read on its own."""
    return json.loads(rf.Scene()._restoreCheckpoint(os.fspath(path), True).decode("utf-8"))


def _plain(o):
    if hasattr(o, "item"):  # numpy scalars
        return o.item()
    raise TypeError(f"{type(o).__name__} in the runner state is not JSON")


def _normalized(o):
    return json.loads(json.dumps(o, sort_keys=True, default=_plain))


def run_identity(manifest_extra, p, max_stage_steps, snapshots):
    """What a resumed run must share with the run that wrote the checkpoint (not the thread
    count, nor where the specimen file lies)."""
    return _normalized({"test": manifest_extra["test"], "protocol": manifest_extra["protocol"],
                        "effects": manifest_extra["effects"], "specimen": manifest_extra["specimen"]["sha256"],
                        "parameters": p, "max_stage_steps": max_stage_steps, "snapshots": sorted(snapshots)})


class NoCheckpoints:
    """The position of a run on an engine that takes no checkpoints (the stock-YADE reference):
    every stage runs from its start, and nothing is saved."""

    def resume(self):
        raise ValueError("this engine's runs take no checkpoints: there is nothing to resume from")

    def done(self, stage):
        return False

    def enter(self, stage):
        return True

    def call(self, equilibrate):
        return equilibrate()

    def hold_hooks(self):
        return {}

    def finish(self):
        pass

    def summary(self, run_seconds):
        return {"saved": 0, "seconds": 0.0, "share_of_run": 0.0, "path": None}


class RunCheckpoints:
    """The checkpoints of one oedometer run on our engine, and its position: the stage in
    progress (0: seating) and the equilibrium calls within it (0: the stage's own; 1, 2...: the
    increments of an E2 hold). The engine's equilibrium calls go through call(); what the run
    has produced is the driver's RunRecord `record`, saved with the scene and restored into it."""

    def __init__(self, S, record, outdir, identity, every_steps=None, every_s=None, log=print):
        if every_steps is not None and not (int(every_steps) == every_steps and every_steps >= 1):
            raise ValueError(f"checkpoint every {every_steps!r} steps: must be a whole number >= 1")
        if every_s is not None and not (every_s > 0):
            raise ValueError(f"checkpoint every {every_s!r} s: must be > 0")
        self.S, self.record, self.log = S, record, log
        self.path = checkpoint_path(outdir)
        self.identity = _normalized(identity)
        self.every_steps, self.every_s = every_steps, every_s
        self.stage, self.results, self.call_state, self.hold_start = None, [], None, None
        self._resume = None  # the position resumed from, until the run reaches it
        self._last_iter, self._last_time = self.S.iter, time.monotonic()
        self.saves, self.seconds = 0, 0.0

    # ---- restart
    def resume(self):
        """Restore the scene and the runner's state from the checkpoint in the output folder."""
        if not os.path.exists(self.path):
            raise ValueError(f"{self.path}: no checkpoint to resume from (run with checkpoint_every_steps, or "
                             f"--checkpoint-every, first)")
        data = self.S.restoreCheckpoint(self.path)
        try:
            st = json.loads(data.decode("utf-8"))
        except ValueError as e:
            raise ValueError(f"checkpoint {self.path}: the runner state is not readable JSON ({e})") from None
        if not isinstance(st, dict) or st.get("format") != FORMAT:
            raise ValueError(f"checkpoint {self.path}: runner state format "
                             f"{st.get('format') if isinstance(st, dict) else None!r}; this version reads {FORMAT!r}")
        mine, theirs = self.identity, st["identity"]
        for k in sorted(set(mine) | set(theirs)):
            if mine.get(k) != theirs.get(k):
                raise ValueError(f"checkpoint {self.path}: written by a run with another {k}; resume with the same "
                                 f"test, specimen, parameters, effects and options")
        rec = self.record
        rec.rows[:], rec.grains[:], rec.strong[:] = st["rows"], st["grains"], st["strong"]
        rec.packing[:] = st.get("packing", [])  # absent from checkpoints written before packing.csv
        rec.h0, rec.e0, rec.bonds0, rec.e0_envelope = st["h0"], st["e0"], st["bonds0"], st["e0_envelope"]
        self._resume = st["position"]
        self._last_iter, self._last_time = self.S.iter, time.monotonic()
        at = "the end of the run" if self._resume == FINISHED else f"stage {self._resume['stage']}"
        self.log(f"resuming from {self.path}: {at}, step {self.S.iter}")
        if st.get("threads") != rf.numThreads():
            self.log(f"note: the checkpoint was written with {st.get('threads')} threads, this run has "
                     f"{rf.numThreads()} (positions do not depend on it; energy totals may, in their last bits)")

    def _resuming(self, stage):
        at = self._resume
        return at is not None and at != FINISHED and at["stage"] == stage

    # ---- position
    def done(self, stage):
        """True when `stage` ended before the checkpoint the run resumed from."""
        at = self._resume
        return at is not None and (at == FINISHED or stage < at["stage"])

    def enter(self, stage):
        """Stage `stage` begins; True when its opening actions (relative humidity...) are to be
        done now, False when it ended before the checkpoint or the run resumes inside it."""
        if self.done(stage):
            return False
        self.stage, self.results, self.call_state = stage, [], None
        if self._resuming(stage):
            self.hold_start = self._resume["hold_start"]
            return False
        self.hold_start = None
        return True

    def call(self, equilibrate):
        """One equilibrium call of the stage: equilibrate(**hooks) runs servo_then_hold with
        on_chunk (and resume) as given. A call that ended before the checkpoint returns its result."""
        j = len(self.results)
        if self._resuming(self.stage) and j < len(self._resume["results"]):
            steps, ok = self._resume["results"][j]
        elif self._resuming(self.stage):
            at, self._resume = self._resume, None
            steps, ok = equilibrate(on_chunk=self._chunk, resume=tuple(at["call_state"]))
        else:
            steps, ok = equilibrate(on_chunk=self._chunk)
        self.results.append([int(steps), bool(ok)])
        self.call_state = None
        return steps, ok

    def hold_hooks(self):
        """Keywords for holds.hold: the hold's start lab time, and a lab-time advance that skips the
        increments made before the checkpoint (increment k precedes call k + 1)."""
        if self.hold_start is None:
            self.hold_start = self.S.labTime

        def advance(dt):
            if self._resuming(self.stage) and len(self.results) <= len(self._resume["results"]):
                return 0
            return self.S.advanceLabTime(dt)
        return {"start": self.hold_start, "advance": advance}

    # ---- saving
    def _chunk(self, steps, held):
        self.call_state = [int(steps), bool(held)]
        stop = _stop_request["signal"]
        due = ((self.every_steps is not None and self.S.iter - self._last_iter >= self.every_steps)
               or (self.every_s is not None and time.monotonic() - self._last_time >= self.every_s))
        if due or stop:
            self.save()
        if stop:
            _stop_request["signal"] = None
            self.log(f"signal {signal.Signals(stop).name}: checkpoint saved at step {self.S.iter} to {self.path}; "
                     f"resume with --resume")
            raise Stopped(stop, self.path, self.S.iter)

    def save(self, position=None):
        """Check the state (StabilityError: the last good checkpoint stays), then replace it."""
        t = time.perf_counter()
        self.S.checkStability()
        if position is None:
            position = {"stage": self.stage, "results": self.results, "call_state": self.call_state,
                        "hold_start": self.hold_start}
        rec = self.record
        state = {"format": FORMAT, "identity": self.identity, "position": position, "rows": rec.rows,
                 "grains": rec.grains, "strong": rec.strong, "packing": rec.packing, "h0": rec.h0, "e0": rec.e0,
                 "e0_envelope": rec.e0_envelope, "bonds0": rec.bonds0, "threads": rf.numThreads()}
        self.S.saveCheckpoint(self.path, json.dumps(state, default=_plain).encode("utf-8"))
        self.seconds += time.perf_counter() - t
        self.saves += 1
        self._last_iter, self._last_time = self.S.iter, time.monotonic()

    def finish(self):
        """The run's last checkpoint, at its end (when checkpointing): a resume then only rewrites
        the outputs."""
        if self.every_steps is not None or self.every_s is not None:
            self.save(FINISHED)

    def summary(self, run_seconds):
        return {"saved": self.saves, "seconds": self.seconds,
                "share_of_run": self.seconds / run_seconds if run_seconds > 0 else 0.0, "path": self.path}
