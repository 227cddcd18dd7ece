"""Designs of model runs and the emulators the diagnosis uses (docs/diagnosis.md).

Inputs are in the unit box: the calibration parameters (candidates.CalibrationParameter) and,
for a candidate, its strength s / hi. The base emulator is over the calibration only; each
candidate's emulator is over calibration + strength, trained on its own Latin hypercube plus the
base runs (strength 0), so that its slice at strength 0 is the null model of that candidate's
test. With a paired design, a candidate's training runs come in pairs instead (with and without
the effect, on the same packing) and its emulator is the base's plus an emulated difference
(PairedCurveEmulator). Every emulator is checked on its own held-out runs (GPEmulator.check); one
that fails stops the diagnosis (EmulatorInvalid).

Curves of strain are emulated by their increments, the wetting and the holds after it from the
reading before the wetting (diagnosis.increments.Coordinates). Fits use each
emulator's mean with a fixed emulator variance per increment: the mean square of its
predictive s.d. over its held-out design (typical_sd). With the s.d. of each input point
instead, a fit far from the data would drift to where the emulator knows least (a larger
variance excuses a larger misfit), and an effect would seem to help by that alone."""
from dataclasses import dataclass, field

import numpy as np
from scipy import stats

from rockfill.diagnosis.model.emulator import EmulatorInvalid, GPEmulator, accept, latin_hypercube, require_points, validation_of
from rockfill.diagnosis.statistics.fitting import Predictor
from rockfill.diagnosis.model.runs import RunRequest

BASE = "base"


@dataclass
class Space:
    """The calibration parameters, the candidates and the nominal calibration (unit box)."""
    calibration: list
    candidates: list
    nominal: np.ndarray = None

    def __post_init__(self):
        if self.nominal is None:
            self.nominal = np.full(len(self.calibration), 0.5)

    @property
    def p(self):
        return len(self.calibration)

    def candidate(self, name):
        return next(c for c in self.candidates if c.name == name)

    def calibration_values(self, u):
        return {c.name: c.from_unit(float(x)) for c, x in zip(self.calibration, u)}

    def request_inputs(self, u, strengths=None):
        """(calibration tuple, effects tuple) of a RunRequest at unit calibration u and
        {candidate: unit strength}."""
        calib = tuple(sorted(self.calibration_values(u).items()))
        effects = []
        for name, su in (strengths or {}).items():
            c = self.candidate(name)
            effects.append((name, c.engine_value(float(su) * c.hi)))
        return calib, tuple(sorted(effects))


class _IncrementEmulator:
    """What CurveEmulator and PairedCurveEmulator share: readings from emulated coordinates
    (self.coordinates: Coordinates; None: the outputs as they are)."""

    def _cumulative(self, Z):
        return self.coordinates.to_readings(Z) if self.coordinates is not None else Z

    def _increments(self, Y):
        return self.coordinates.to_coordinates(Y) if self.coordinates is not None else np.asarray(Y, float)

    def predict(self, U, include_noise=False):
        """(mean, sd) of the readings, from the coordinates' (independent variances)."""
        mean, sd = self.predict_increments(U, include_noise)
        var = self.coordinates.readings_variance(sd ** 2) if self.coordinates is not None else sd ** 2
        return self._cumulative(mean), np.sqrt(var)

    def set_typical_sd(self, X):
        """The RMS over inputs X (the held-out design) of the s.d. of the mean response of each
        emulated output (increment)."""
        self.typical_sd = (np.sqrt(np.mean(self.predict_increments(X)[1] ** 2, axis=0)) if len(X)
                           else np.zeros(self.n_out))

    def validate(self, X, Y):
        """Coverage of new runs (seed noise, and an effect's scatter, included) on held-out runs X, Y
        (Y: readings), over the emulated increments. Per-output fields in the numbering of all
        increments (NaN: a constant one). EmulatorInvalid when there is nothing to check."""
        checked = self._emulated()
        if not checked.any():
            raise EmulatorInvalid("no output varies over the training runs: nothing to emulate")
        require_points(len(X))
        mean, sd = self.predict_increments(np.asarray(X, float), include_noise=True)
        v = validation_of(self._increments(Y)[:, checked], mean[:, checked], sd[:, checked])
        for name in ("coverage_90_per_output", "coverage_95_per_output", "rmse_per_output"):
            full = np.full(checked.size, np.nan)
            full[checked] = getattr(v, name)
            setattr(v, name, full)
        v.interpolating = self.interpolating()
        return v

    def check(self, X, Y):
        """validate(), with GPEmulator's pooled thresholds: EmulatorInvalid when it fails."""
        return accept(self.validate(X, Y))


class CurveEmulator(_IncrementEmulator):
    """Independent GPs (GPEmulator) for the outputs that vary over the training runs; the others
    are constants (a reading that no run moves, e.g. the strain at seating). With coordinates
    (Coordinates of the tests' readings) the outputs are cumulative curves and the GPs emulate
    their coordinates (increments, mostly): predict_mean gives the readings, the s.d.s
    (predict_increments, typical_sd, check) are of the coordinates, independent of each other."""

    def __init__(self, X, Y, seed=0, n_restarts=1, coordinates=None, strength_noise=False):
        X, Y = np.asarray(X, float), np.asarray(Y, float)
        self.coordinates = coordinates
        Z = self._increments(Y)
        self.d, self.n_out = X.shape[1], Z.shape[1]
        spread = Z.max(0) - Z.min(0)
        self.varying = spread > 1e-12 * max(1.0, float(np.abs(Z).max()))
        self.constant = Z.mean(0)
        self.gp = None
        if self.varying.any():
            self.gp = GPEmulator(bounds=[(0.0, 1.0)] * self.d, n_restarts=n_restarts, seed=seed,
                                 strength_noise=strength_noise)
            self.gp.fit(X, Z[:, self.varying])
        self.n_train = len(X)

    def predict_increments(self, U, include_noise=False):
        """(mean, sd) of the emulated outputs (the coordinates, with coordinates), (k, n_out) each, at
        unit inputs U (k x d); sd of the mean response unless include_noise (a new run, seed
        noise included)."""
        U = np.atleast_2d(np.asarray(U, float))
        mean = np.tile(self.constant, (len(U), 1))
        sd = np.zeros_like(mean)
        if self.gp is not None:
            m, s = self.gp.predict(U, include_noise=include_noise)
            mean[:, self.varying], sd[:, self.varying] = m.reshape(len(U), -1), s.reshape(len(U), -1)
        return mean, sd

    def predict_mean(self, U):
        """The mean readings only (k, n_out), without the predictive variance (what fits need, and
        much cheaper). Reads GPEmulator's output scaling (its y_mean, y_sd: inputs are already
        in the unit box, so no input scaling is needed)."""
        U = np.atleast_2d(np.asarray(U, float))
        mean = np.tile(self.constant, (len(U), 1))
        if self.gp is not None:
            mean[:, self.varying] = self.gp.mean_standardised(U) * self.gp.y_sd + self.gp.y_mean
        return self._cumulative(mean)

    def seed_variance(self):
        """The fitted nugget of each emulated output (the run-to-run scatter the GP did not
        explain): the seed-to-seed variance pooled over the design; 0 for constant outputs."""
        out = np.zeros(self.n_out)
        if self.gp is not None:
            out[self.varying] = self.gp.noise_variance()
        return out

    def interpolating(self):
        """GPEmulator.interpolating in the numbering of all outputs."""
        outputs = np.flatnonzero(self.varying)
        if self.gp is None:
            return [[] for _ in range(self.d)]
        return [outputs[k].tolist() for k in self.gp.interpolating()]

    def _emulated(self):
        return self.varying


class PairedCurveEmulator(_IncrementEmulator):
    """A candidate's emulator from paired runs (common random numbers): every design run with the
    effect has a partner without it, on the same packing and calibration, and a GP (CurveEmulator,
    with StrengthScaledNoise) emulates their difference in increments, anchored at 0 at strength
    0. The packing's own scatter, shared by the pair, drops out of the effect's emulated shift,
    and an increment that the effect never moves is the base's exactly: a chance correlation
    between the design's strengths and its packings cannot make an effect seem to act there.
    Prediction: the base emulator at the calibration + the difference at (calibration, strength);
    the variances add (independent GPs)."""

    def __init__(self, base, X, Y_effect, Y_pair, anchors, seed=0, n_restarts=1):
        X = np.asarray(X, float)
        self.base, self.coordinates = base, base.coordinates
        self.d, self.n_out = X.shape[1], base.n_out
        D = self._increments(Y_effect) - self._increments(Y_pair)
        A = np.unique(np.asarray(anchors, float).reshape(-1, self.d - 1), axis=0)
        self.delta = CurveEmulator(np.vstack([X, np.hstack([A, np.zeros((len(A), 1))])]),
                                   np.vstack([D, np.zeros((len(A), self.n_out))]), seed=seed, n_restarts=n_restarts,
                                   strength_noise=True)
        self.n_train = len(X)

    def predict_increments(self, U, include_noise=False):
        U = np.atleast_2d(np.asarray(U, float))
        mb, sb = self.base.predict_increments(U[:, :-1], include_noise)
        md, sd = self.delta.predict_increments(U, include_noise)
        return mb + md, np.sqrt(sb ** 2 + sd ** 2)

    def predict_mean(self, U):
        U = np.atleast_2d(np.asarray(U, float))
        return self.base.predict_mean(U[:, :-1]) + self._cumulative(self.delta.predict_mean(U))

    def seed_variance(self):
        return self.base.seed_variance() + self.delta.seed_variance()

    def interpolating(self):
        """Per input, the outputs where the base's GP (calibration inputs) or the difference's
        GP interpolates its runs."""
        base = self.base.interpolating() + [[]]
        return [sorted(set(b) | set(d)) for b, d in zip(base, self.delta.interpolating())]

    def _emulated(self):
        return self.base.varying | self.delta.varying


MIN_HOLDOUT = 10       # emulator.require_points
TRAIN_SEED0 = 2000     # training runs: seeds 2001, 2002, ...
HOLDOUT_SEED0 = 3000   # held-out runs: seeds 3001, 3002, ...: packings no training run uses
WAVE_SEED0 = 4000      # the sequential design's wave w: seeds 4000 + 100 w + 1, ...


@dataclass
class DesignSizes:
    """The design's sizes; the defaults are the configuration docs/results/diagnosis-validation.md validates."""
    base_train: int = 10
    candidate_train: int = 12
    holdout: int = 10
    replicates: int = 8
    seed: int = 2024
    paired: bool = True   # each candidate training run gets a partner without the effect (PairedCurveEmulator)
    wave: int = 6         # runs added to a candidate's design per wave of the sequential design
    max_waves: int = 2    # waves before a candidate whose check still fails is "emulator-limited"


@dataclass
class Design:
    """Unit inputs of the runs of each emulator: train and held-out; paired: each candidate's
    training run is also run without the effect, on the same packing (its partner)."""
    train: dict = field(default_factory=dict)
    holdout: dict = field(default_factory=dict)
    paired: bool = False

    @staticmethod
    def make(space, sizes):
        d = Design(paired=sizes.paired)
        p = space.p
        d.train[BASE] = latin_hypercube([(0.0, 1.0)] * p, sizes.base_train, sizes.seed)
        d.holdout[BASE] = latin_hypercube([(0.0, 1.0)] * p, sizes.holdout, sizes.seed + 1)
        for i, c in enumerate(space.candidates):
            d.train[c.name] = latin_hypercube([(0.0, 1.0)] * (p + 1), sizes.candidate_train, sizes.seed + 10 + 2 * i)
            d.holdout[c.name] = latin_hypercube([(0.0, 1.0)] * (p + 1), sizes.holdout, sizes.seed + 11 + 2 * i)
        return d


def _requests(space, dataset, u, strengths, seed):
    calib, effects = space.request_inputs(u, strengths)
    return [RunRequest(t.test, tuple(t.points()), calib, effects, int(seed)) for t in dataset.tests]


def run_points(evaluator, space, dataset, points, outputs):
    """Evaluate design points [(unit calibration, {candidate: unit strength}, seed)] on every test
    in one batch; returns the outputs (one row per point, NaN rows for failed runs)."""
    reqs = [r for u, s, seed in points for r in _requests(space, dataset, u, s, seed)]
    res = evaluator(reqs)
    k = len(dataset.tests)
    rows = []
    for i in range(len(points)):
        per_test = res[i * k:(i + 1) * k]
        rows.append(outputs(dict(zip(dataset.names, per_test))) if all(r is not None for r in per_test) else None)
    width = next((len(r) for r in rows if r is not None), 0)
    return np.array([r if r is not None else np.full(width, np.nan) for r in rows])


def strain_outputs(results_by_test):
    """The default outputs: eps_v at every reading, tests concatenated."""
    return np.concatenate([np.asarray(r["eps_v"], float) for r in results_by_test.values()])


@dataclass
class Emulators:
    """The fitted emulators, their held-out validations and the runs they came from."""
    space: Space
    base: CurveEmulator
    candidates: dict
    validation: dict
    runs: dict                 # model -> {"train": (X, Y), "holdout": (X, Y)}
    failed_runs: int = 0

    def emulator(self, name):
        return self.base if name in (None, BASE) else self.candidates[name]

    def predictor(self, name=None):
        """The emulator's mean readings with the typical s.d. of each emulated coordinate
        (module docstring): what fits use."""
        emu = self.emulator(name)

        def predict(U):
            mean = emu.predict_mean(U)
            return mean, np.tile(emu.typical_sd, (len(mean), 1))
        return Predictor(name or BASE, emu.d, predict)


def design_points(space, design, train_seed0=TRAIN_SEED0, holdout_seed0=HOLDOUT_SEED0):
    """[(model, role, unit inputs)] -> design points, each run on a packing of its own: training
    runs on seeds train_seed0 + 1, + 2, ... (the nugget then carries the packing noise of as many
    packings as runs), held-out runs on holdout_seed0 + 1, ... (packings no training run uses:
    the check sees what a new specimen brings); with a paired design, then a partner (role "pair":
    the same inputs, seed and calibration, strength 0) for each candidate training run."""
    entries = []
    for model in design.train:
        for role, X in (("train", design.train[model]), ("holdout", design.holdout[model])):
            for x in X:
                entries.append((model, role, x))
    points, count = [], {"train": 0, "holdout": 0}
    for model, role, x in entries:
        u, strengths = (x, {}) if model == BASE else (x[:space.p], {model: x[space.p]})
        count[role] += 1
        points.append((u, strengths, (holdout_seed0 if role == "holdout" else train_seed0) + count[role]))
    if design.paired:
        for i in [i for i, (model, role, _) in enumerate(entries) if model != BASE and role == "train"]:
            model, _, x = entries[i]
            entries.append((model, "pair", x))
            points.append((x[:space.p], {}, points[i][2]))
    return entries, points


def _split(entries, Y, model, role, p):
    rows = [i for i, e in enumerate(entries) if e[0] == model and e[1] == role and not np.isnan(Y[i]).any()]
    X = np.array([entries[i][2] for i in rows]).reshape(len(rows), -1)
    return X, Y[rows]


def _pairs(entries, Y, model):
    """(X, readings with the effect, readings of their partners) of a paired design's training
    runs whose run and partner both ran."""
    runs = [i for i, e in enumerate(entries) if e[0] == model and e[1] == "train"]
    partners = [i for i, e in enumerate(entries) if e[0] == model and e[1] == "pair"]
    ok = [(i, j) for i, j in zip(runs, partners) if not (np.isnan(Y[i]).any() or np.isnan(Y[j]).any())]
    X = np.array([entries[i][2] for i, _ in ok]).reshape(len(ok), -1)
    return X, Y[[i for i, _ in ok]], Y[[j for _, j in ok]]


def deciding_outputs(dataset, phases=("wetting", "hold")):
    """Indices (all tests' readings concatenated) of the increments that decide between the
    candidates of a wetting test: those read in a wetting or hold stage."""
    out, offset = [], dataset.slices()
    for t in dataset.tests:
        out += [offset[t.test].start + i for i, ph in enumerate(t.phase) if ph in phases]
    return out


def max_outside(n, level=0.95, alpha=0.05):
    """The most held-out runs of n that may fall outside an output's nominal `level` interval
    before its emulator is said to fail there: the binomial (n, 1 - level) count exceeded with
    probability <= alpha by an emulator that is right (2 of 10 at the defaults)."""
    return int(stats.binom.isf(alpha, n, 1 - level))


def output_problems(validation, outputs, strength_input=None):
    """Why an emulator fails on the deciding outputs: those where more held-out runs fall outside
    the 95 % interval than max_outside allows, and (a candidate's) those where it interpolates in
    the strength. [] when it passes."""
    n = validation["n_points"]
    cov = validation["coverage_95_per_output"]
    limit = max_outside(n)
    bad = [k for k in outputs if cov[k] is not None and not np.isnan(cov[k]) and round((1 - cov[k]) * n) > limit]
    out = [f"reading {k + 1}: {round((1 - cov[k]) * n)} of {n} held-out runs outside its 95 % interval "
           f"(at most {limit} allowed)" for k in bad]
    if strength_input is not None:
        interp = [k for k in validation["interpolating"][strength_input] if k in outputs]
        out += [f"reading {k + 1}: interpolates in the strength" for k in interp]
    return out


def _fit_model(m, runs, emus, space, coordinates, paired, restarts, seed):
    X, Yt = runs[m]["train"]
    if m == BASE:
        return CurveEmulator(X, Yt, seed=seed, n_restarts=restarts, coordinates=coordinates)
    Xb, Yb = runs[BASE]["train"]
    if paired:
        Xp, Yp = runs[m]["pair"]
        return PairedCurveEmulator(emus[BASE], X, Yt, Yp, np.vstack([Xb, X[:, :space.p]]), seed=seed,
                                   n_restarts=restarts)
    X = np.vstack([X, np.hstack([Xb, np.zeros((len(Xb), 1))])])
    return CurveEmulator(X, np.vstack([Yt, Yb]), seed=seed, n_restarts=restarts, coordinates=coordinates,
                         strength_noise=True)


def _checked(emu, holdout, deciding, strength_input):
    """(validation summary, problems): the pooled check (EmulatorInvalid: refused) and the
    per-output check on the deciding increments."""
    emu.set_typical_sd(holdout[0])
    try:
        checked = emu.validate(*holdout)
    except EmulatorInvalid as e:
        return {"refused": str(e)}, [str(e)]
    v = checked.summary()
    try:
        accept(checked)
        problems = []
    except EmulatorInvalid as e:
        problems = [str(e)]
    return v, problems + (output_problems(v, deciding, strength_input) if deciding else [])


def _wave(evaluator, space, dataset, outputs, sizes, m, wave, paired):
    """New training runs for emulator m (a Latin hypercube of its own seed, each on a new
    packing): (X, Y, Y of the partners or None)."""
    d = space.p + (0 if m == BASE else 1)
    X = latin_hypercube([(0.0, 1.0)] * d, sizes.wave, sizes.seed + 1000 * wave + 7 * len(m))
    seeds = [WAVE_SEED0 + 100 * wave + i for i in range(1, len(X) + 1)]
    pts = [((x, {}) if m == BASE else (x[:space.p], {m: x[space.p]})) + (sd,) for x, sd in zip(X, seeds)]
    Y = run_points(evaluator, space, dataset, pts, outputs)
    paired = paired and m != BASE
    Yp = run_points(evaluator, space, dataset, [(u, {}, sd) for u, _, sd in pts], outputs) if paired else None
    ok = ~np.isnan(Y).any(axis=1) & (~np.isnan(Yp).any(axis=1) if paired else True)
    return X[ok], Y[ok], (Yp[ok] if paired else None)


def fit_emulators(evaluator, space, dataset, design, replicates_Y=None, outputs=strain_outputs, log=print,
                  restarts=1, deciding=None, sizes=None):
    """Run the design (one batch), fit and check every emulator. replicates_Y: outputs of the
    replicate runs at the nominal calibration (extra base training runs). deciding: the outputs
    checked one by one (deciding_outputs). An emulator that fails there, or fails the pooled
    check, gets up to sizes.max_waves waves of sizes.wave new training runs (the sequential
    design). A candidate's still failing is "emulator-limited" (validation["limited"]: the
    reasons): it is kept for the report, and the diagnosis does not test it. The base emulator
    still failing raises EmulatorInvalid (the validations on the exception), as does any emulator
    with too few held-out runs."""
    # curves of strain are emulated in their coordinates; other outputs (features) as they are
    coordinates = dataset.coordinates() if outputs is strain_outputs else None
    sizes = sizes or DesignSizes(paired=design.paired)
    entries, points = design_points(space, design)
    Y = run_points(evaluator, space, dataset, points, outputs)
    failed = int(np.isnan(Y).any(axis=1).sum())
    runs = {m: {r: _split(entries, Y, m, r, space.p) for r in ("train", "holdout")} for m in design.train}
    Xb, Yb = runs[BASE]["train"]
    if replicates_Y is not None and len(replicates_Y):
        Xb = np.vstack([Xb, np.tile(space.nominal, (len(replicates_Y), 1))])
        Yb = np.vstack([Yb, replicates_Y])
    runs[BASE]["train"] = (Xb, Yb)
    if design.paired:
        for m in design.train:
            if m != BASE:
                X, Yt, Yp = _pairs(entries, Y, m)
                runs[m]["train"], runs[m]["pair"] = (X, Yt), (X, Yp)
    emus, validation, refused = {}, {}, []
    for i, m in enumerate(design.train):  # the base first: a paired candidate's emulator builds on it
        too_few = len(runs[m]["holdout"][0]) < MIN_HOLDOUT
        strength_input = None if m == BASE else space.p
        emus[m] = _fit_model(m, runs, emus, space, coordinates, design.paired, restarts, i)
        validation[m], problems = _checked(emus[m], runs[m]["holdout"], deciding, strength_input)
        wave = 0
        while problems and not too_few and wave < sizes.max_waves:
            wave += 1
            X, Yt, Yp = _wave(evaluator, space, dataset, outputs, sizes, m, wave, design.paired)
            failed += sizes.wave - len(X)
            runs[m]["train"] = tuple(np.vstack([a, b]) for a, b in zip(runs[m]["train"], (X, Yt)))
            if design.paired and m != BASE:
                runs[m]["pair"] = tuple(np.vstack([a, b]) for a, b in zip(runs[m]["pair"], (X, Yp)))
            emus[m] = _fit_model(m, runs, emus, space, coordinates, design.paired, restarts, i)
            validation[m], problems = _checked(emus[m], runs[m]["holdout"], deciding, strength_input)
            log(f"diagnosis: emulator {m}: wave {wave}: {len(X)} more training runs, "
                + ("passes" if not problems else f"{len(problems)} problem(s) left"))
        validation[m]["waves"] = wave
        if problems and (m == BASE or too_few):
            refused.append(f"{m}: {'; '.join(problems)}")
        elif problems:
            validation[m]["limited"] = problems
        n_train = len(runs[m]["train"][0])
        log(f"diagnosis: emulator {m}: {n_train} training runs{' (paired)' if m != BASE and design.paired else ''}, "
            + (f"held-out coverage 95 % {validation[m]['coverage_95']:.0%}" if "refused" not in validation[m]
               else "REFUSED") + (" (emulator-limited)" if "limited" in validation[m] else ""))
    em = Emulators(space, emus.pop(BASE), emus, validation, runs, failed)
    if refused:
        err = EmulatorInvalid("; ".join(refused))
        err.emulators = em
        raise err
    return em
