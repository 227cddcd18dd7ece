"""Null and power calibrated by simulation at the fitted calibration, the Holm family, the
common covariance of HOW FAR, the user's noise terms and the per-output emulator check
(docs/diagnosis.md). Analytic where possible; the pipeline's use of them on the analytic stand-in."""
import dataclasses
import math

import numpy as np
import pytest

from rockfill.diagnosis.analysis import gap_shrinkage, simulation
from rockfill.diagnosis.analysis.attribution import family_levels
from rockfill.diagnosis.model import designs, runs
from rockfill.diagnosis.statistics import noise as noisemod
from rockfill.diagnosis.statistics.fitting import Likelihood, State
from rockfill.diagnosis.data import observations
from rockfill.inputs import params


def _dataset(values, sigma=1e-4, phases=None):
    n = len(values)
    phases = phases or ["seating"] + ["loading"] * (n - 1)
    t = observations.TestData("DU50.2", "x.csv", {}, np.arange(n), phases, np.linspace(5, 1000, n), np.zeros(n),
                 np.asarray(values, float), np.full(n, sigma), np.arange(1, n + 1))
    return observations.Dataset([t])


def _noise(Y):
    return noisemod.noise_model({"DU50.2": np.asarray(Y, float)}, list(range(1, len(Y) + 1)))


def test_snap_and_inflation():
    assert simulation.snap([0.512, 0.026, 0.974]).tolist() == pytest.approx([0.5, 0.05, 0.95])
    assert simulation.snap([0.2001], up=True)[0] == pytest.approx(0.25) and simulation.snap([0.2], up=True)[0] == 0.2
    assert simulation.inflation([1.0, 1.0], 0.5) == 2.0 and simulation.inflation([0.1, 0.2], 0.5) == 1.0


def test_pseudo_dataset_draws_lab_noise_at_the_lab_sd():
    ds = _dataset(np.zeros(2000), sigma=2e-4)
    y = np.linspace(0, 1e-2, 2000)
    p = simulation.pseudo_dataset(ds, y, np.random.default_rng(3))
    r = p.tests[0].value - y
    assert abs(r.std() - 2e-4) < 0.1 * 2e-4 and ds.tests[0].value.sum() == 0  # the original untouched


def test_family_levels_screen_at_all_candidates_and_test_at_the_family():
    assert family_levels(5, 2, 0.05) == (0.01, 0.025)
    assert family_levels(5, 0, 0.05) == (0.01, 0.05)


def test_how_far_uses_one_covariance_for_both_models():
    """The same mean with a larger emulator s.d. shrinks nothing; the truth shrinks the strain RMSE to 0."""
    rng = np.random.default_rng(0)
    truth = np.cumsum(np.r_[0, rng.uniform(1e-4, 3e-4, 9)])
    ds = _dataset(truth)
    noise = _noise(truth + rng.normal(0, 5e-5, (6, 10)) * (np.arange(10) > 0))
    lik = Likelihood(ds, noise)
    off = truth + 3e-4 * (np.arange(10) > 0)

    def state(mean, sd_em):
        return State(np.zeros(1), {"DU50.2": mean}, {"DU50.2": np.full(10, sd_em)}, {}, {}, {})
    same = gap_shrinkage.shrinkage(lik, {"DU50.2": state(off, 0.0)}, {"DU50.2": state(off, 1e-2)})
    assert same["all"]["rmse_ratio"] == pytest.approx(1.0) and same["all"]["rmse_strain_ratio"] == pytest.approx(1.0)
    right = gap_shrinkage.shrinkage(lik, {"DU50.2": state(off, 0.0)}, {"DU50.2": state(truth, 0.0)})
    assert right["all"]["after"]["rmse_strain"] == 0 and right["all"]["rmse_strain_ratio"] == math.inf
    assert right["all"]["before"]["rmse_strain"] == pytest.approx(3e-4 * math.sqrt(0.9))
    assert right["seating"]["rmse_ratio"] is None  # 0 before and after: no ratio


def test_user_terms_add_relative_variance_to_each_increment_and_none_at_seating():
    Y = np.cumsum(np.r_[0, 1e-3, 2e-3, 1e-3])[None] * np.array([[1.0], [1.1], [0.9], [1.05], [0.95]])
    ds = _dataset(Y.mean(0))
    base = _noise(Y)
    withs = noisemod.with_user_terms(base, ds, discrepancy_cv=0.1, discrepancy_floor=1e-5)
    inc = np.abs(np.diff(np.r_[0, Y.mean(0)]))
    assert withs.extra_inc_var["DU50.2"] == pytest.approx(np.r_[0.0, (0.1 * inc[1:]) ** 2 + 1e-10])
    ds.tests[0].meta = {"specimen_cv": 0.2}
    spec = noisemod.with_user_terms(base, ds)
    assert spec.extra_inc_var["DU50.2"][1:] == pytest.approx((0.2 * inc[1:]) ** 2)
    lik0, lik1 = Likelihood(ds, base), Likelihood(ds, spec)
    extra = np.cumsum(spec.extra_inc_var["DU50.2"])  # independent increments: the variance accumulates
    assert np.diag(lik1.fixed["DU50.2"] - lik0.fixed["DU50.2"]) == pytest.approx(extra)


def test_emulator_output_check_allows_two_of_ten_outside():
    assert designs.max_outside(10) == 2
    v = {"n_points": 10, "coverage_95_per_output": [1.0, 0.8, 0.7, float("nan")], "interpolating": [[], [1]]}
    assert designs.output_problems(v, [0, 1, 3]) == []
    bad = designs.output_problems(v, [0, 1, 2], strength_input=1)
    assert bad == ["reading 3: 3 of 10 held-out runs outside its 95 % interval (at most 2 allowed)",
                   "reading 2: interpolates in the strength"]


def test_design_runs_each_on_its_own_packing_and_held_out_on_packings_no_training_run_uses():
    from rockfill.diagnosis.model.candidates import CalibrationParameter, Candidate
    space = designs.Space([CalibrationParameter("test.bond_strength", 1e6, 1e7, True)], [Candidate("weakeningLoss", 0.9)])
    entries, points = designs.design_points(space, designs.Design.make(space, designs.DesignSizes(base_train=4,
                                                                                                  candidate_train=5, holdout=3, paired=False)))
    train = [p[2] for e, p in zip(entries, points) if e[1] == "train"]
    held = [p[2] for e, p in zip(entries, points) if e[1] == "holdout"]
    assert len(set(train)) == len(train) == 9 and len(set(held)) == len(held) == 6 and not set(train) & set(held)
    assert min(held) > designs.HOLDOUT_SEED0 and min(train) > designs.TRAIN_SEED0


def test_diagnosis_runs_prepare_each_test_with_its_own_bond_stiffness():
    """A cut protocol keeps its test's name, so the study runner prepares it as that test."""
    from rockfill.specimen.cache import preparation_bond_stiffness
    p = params.load_study()
    run, _ = runs.sub_protocol(params.load_protocol("DU50.2"), [(0, 0.0), (1, 24.0), (20, 1.0), (20, 120.0)])
    assert run["name"] == "DU50.2"
    assert preparation_bond_stiffness(p, run["name"]) == p["bond_stiffness_by_test"]["DU50.2"]


def test_null_draws_of_a_candidate_that_moves_nothing_stay_near_the_boundary_mixture():
    """Stand-in, E5 (moves nothing): pseudo-datasets of packings at one calibration give Lambda
    draws whose mean is of the order of the mixture's 0.5, so the inflation stays small."""
    from rockfill.diagnosis.model import candidates, stand_in
    from rockfill.diagnosis.model.twin import reading_points
    space = designs.Space(candidates.parse_calibrations([stand_in.CALIBRATION]), candidates.parse_candidates(["rollingCoefficient=0.5"]))
    pts = reading_points(params.load_protocol("DU50.2"))
    ds = dataclasses.replace(_dataset(np.zeros(len(pts))))
    t = ds.tests[0]
    ds.tests[0] = dataclasses.replace(t, stage=np.array([s for s, _ in pts]), time_h=np.array([h for _, h in pts]),
                                      phase=["seating"] + ["loading"] * (len(pts) - 1))
    sizes = designs.DesignSizes(base_train=10, candidate_train=12, holdout=10, replicates=5, paired=False)
    Yrep = designs.run_points(stand_in.synthetic_evaluator, space, ds, [(space.nominal, {}, s) for s in range(1, 6)],
                              designs.strain_outputs)
    em = designs.fit_emulators(stand_in.synthetic_evaluator, space, ds, designs.Design.make(space, sizes), Yrep,
                               log=lambda m: None, sizes=sizes)
    us, Y, seeds = simulation.null_runs(stand_in.synthetic_evaluator, space, ds, np.array([0.47]), 8)
    assert us.tolist() == [0.45] and seeds == list(range(5001, 5009))
    chi2, lam = simulation.null_statistics(em, ds, Y, seeds, ["rollingCoefficient"], "student",
                                           np.random.default_rng(1))
    assert len(chi2) == 8 and np.all(lam["rollingCoefficient"] >= -1e-9)
    assert simulation.inflation(lam["rollingCoefficient"], simulation.MEAN_NULL_LAMBDA) < 3
