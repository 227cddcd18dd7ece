"""The noise model of the diagnosis (docs/diagnosis.md): the seed-to-seed spread of the DEM
(replicate packings at the nominal calibration) and the lab's uncertainty.

Readings along one curve share most of their packing noise (a looser packing compresses more
at every stress), so the seed part is a covariance, not a list of variances. It is estimated on
the increments of the replicate curves (diagnosis.increments): their sample covariance, the
correlation shrunk towards the identity by Ledoit & Wolf's rule (2004; the replicates are few),
then summed back to the readings. Shrinking the readings' correlation instead would add
independent variance to every reading and bury a step (a collapse, a creep) under the offset
that a softer packing gives all later readings. The lab part is diagonal (independent readings).

A new packing standardised by a variance estimated from R replicates has Student's t with R - 1
degrees of freedom, whose variance is (R - 1) / (R - 3), not 1 (1.4 for R = 8): uncorrected, a
model that is right would show a gap. The seed covariance is multiplied by that factor
(small_sample_factor), so R >= 4. The likelihood then treats each innovation as that t, scaled
to unit variance (NoiseModel.dof = R - 1; None: the normal, LIKELIHOODS): its tails are what a
packing outside the R replicates looks like, and a reading many s.d. out gains a fit only
logarithmically, where under the normal one reading 30 s.d. out outweighs a true effect
elsewhere (docs/diagnosis-statistics.md)."""
from dataclasses import dataclass, field, replace

import numpy as np
from sklearn.covariance import ledoit_wolf

from rockfill.diagnosis.data.increments import cumulative_covariance, to_increments


def shrunk_covariance(Y):
    """(covariance, shrinkage) of the rows of Y (replicates x readings): the s.d. of each reading
    (ddof 1) times the Ledoit-Wolf shrunk correlation. Readings that do not vary get 0 variance."""
    Y = np.asarray(Y, float)
    if len(Y) < 2:
        raise ValueError("a seed-to-seed spread needs at least two replicate runs")
    sd = Y.std(0, ddof=1)
    varying = sd > 1e-12 * max(1.0, float(np.abs(Y).max()))
    corr = np.eye(Y.shape[1])
    shrinkage = 1.0
    if varying.sum() >= 2:
        Z = (Y[:, varying] - Y[:, varying].mean(0)) / Y[:, varying].std(0)
        c, shrinkage = ledoit_wolf(Z)
        d = np.sqrt(np.diag(c))
        corr[np.ix_(varying, varying)] = c / np.outer(d, d)
    return corr * np.outer(sd, sd), float(shrinkage)


MIN_REPLICATES = 4


def small_sample_factor(R):
    """(R - 1) / (R - 3): the variance of t_(R-1), what a seed variance from R replicates is
    multiplied by so that a new packing's standardised residuals have unit variance."""
    if R < MIN_REPLICATES:
        raise ValueError(f"{R} replicate runs: the noise model needs at least {MIN_REPLICATES} "
                         "(its variance is corrected by (R - 1) / (R - 3))")
    return (R - 1) / (R - 3)


def increment_shrunk_covariance(Y):
    """(covariance of the readings, shrinkage) from replicate curves Y (replicates x readings of
    one test): shrunk_covariance of the increments, summed back (module docstring)."""
    Y = np.asarray(Y, float)
    C_inc, shrinkage = shrunk_covariance(to_increments(Y, [slice(None)]))
    return cumulative_covariance(C_inc), shrinkage


LIKELIHOODS = ("student", "normal")


@dataclass
class NoiseModel:
    """Per test: replicate runs (R x n readings), their mean and shrunk covariance; dof: the
    Student t d.o.f. of the innovations (None: normal)."""
    seeds: list
    replicates: dict
    cov_seed: dict
    shrinkage: dict
    dof: float = None
    extra_inc_var: dict = field(default_factory=dict)  # {test: variance of each increment}: user terms

    def describe_likelihood(self):
        return (f"Student t with {self.dof:g} d.o.f. (R - 1), unit variance" if self.dof
                else "normal")

    def sd_seed(self, test):
        return np.sqrt(np.diag(self.cov_seed[test]))

    def summary(self, dataset):
        return {t.test: {"replicates": int(len(self.replicates[t.test])), "shrinkage": self.shrinkage[t.test],
                         "median_sd_seed": float(np.median(self.sd_seed(t.test))),
                         "max_sd_seed": float(np.max(self.sd_seed(t.test))),
                         "median_sd_lab": float(np.median(t.sigma))} for t in dataset.tests}


def noise_model(replicates_by_test, seeds, likelihood="student"):
    """replicates_by_test: {test: (R x n) eps_v of the replicate runs}; likelihood: one of
    LIKELIHOODS (student: t with R - 1 d.o.f., the fewest replicates of any test)."""
    if likelihood not in LIKELIHOODS:
        raise ValueError(f"likelihood = {likelihood!r}: must be one of {', '.join(LIKELIHOODS)}")
    cov, shrink = {}, {}
    for test, Y in replicates_by_test.items():
        C, shrink[test] = increment_shrunk_covariance(Y)
        cov[test] = small_sample_factor(len(Y)) * C
    dof = float(min(len(Y) for Y in replicates_by_test.values()) - 1) if likelihood == "student" else None
    return NoiseModel(list(seeds), {k: np.asarray(v, float) for k, v in replicates_by_test.items()}, cov, shrink,
                      dof)


def with_user_terms(noise, dataset, discrepancy_cv=0.0, discrepancy_floor=0.0, specimen_cv=None):
    """The noise model with the user's terms added to each increment's variance (independent
    between increments, like the packing part):
    - the lab specimen's own variability: (cv |mean increment|)^2, cv a test's sidecar
      `specimen_cv` (specimen_cv: {test: cv} overrides; the replicates' mean increments);
    - a model discrepancy for what the 2D model cannot represent: (discrepancy_cv |mean increment|)^2
      + discrepancy_floor^2 (strain units; the floor gives readings the model hardly moves, e.g.
      holds, a discrepancy too)."""
    specimen_cv = dict(specimen_cv or {})
    extra = {}
    for t in dataset.tests:
        cv = float(specimen_cv.get(t.test, t.meta.get("specimen_cv", 0.0) if t.meta else 0.0))
        mean_inc = np.abs(to_increments(noise.replicates[t.test].mean(0)[None], [slice(None)])[0])
        extra[t.test] = (cv ** 2 + discrepancy_cv ** 2) * mean_inc ** 2 + discrepancy_floor ** 2
        extra[t.test][np.asarray(t.stage) == 0] = 0.0  # seating: eps_v = 0 by definition
    return replace(noise, extra_inc_var=extra)


def noise_model_of_runs(dataset, Y, seeds, likelihood="student"):
    """noise_model of runs Y (runs x readings, the dataset's tests concatenated) on seeds."""
    sl = dataset.slices()
    return noise_model({t: Y[:, sl[t]] for t in dataset.names}, list(seeds), likelihood)
