"""The likelihood of readings given a model prediction, and its maximisation (docs/diagnosis.md).

Per test, the residual r = y - m has covariance Sigma = diag(sigma_lab^2) + Sigma_seed +
M diag(sigma_em^2) M' (lab, seed-to-seed, emulator; sigma_em the emulator s.d. of each emulated
coordinate and M the map from coordinates to readings, diagnosis.increments.Coordinates: the
cumulative sum T where the coordinates are the increments); tests are independent. It is
computed in increments, D r with D Sigma D' (D = T^-1), which gives the same innovations. With Sigma = L L' (L lower,
readings in test order), the innovations w = L^-1 r are the standardised surprise of each
reading given the earlier ones of its test: independent N(0, 1) when the model is right, and
sum w^2 = r' Sigma^-1 r. They are the residuals of the heat map and of chi2/n. Their density
is the noise model's (noise.NoiseModel.dof): Student t with R - 1 d.o.f. at unit variance (a
new packing against R replicates), or the normal.

Maximisation: a grid over the free unit-box inputs, zoomed around the best point a few times
(the emulator is cheap in batches; a grid does not stop at a local optimum of a flat,
noisy likelihood)."""
import math
from dataclasses import dataclass

import numpy as np
from scipy import linalg, special

from rockfill.diagnosis.data.increments import Coordinates, cumulative_covariance, increment_covariance, to_increments
from rockfill.diagnosis.statistics.hypothesis_tests import unit_t_scale2

GRID = {1: 41, 2: 21, 3: 11, 4: 7}
ZOOMS = 3
CHUNK = 1500


def innovations(y, mean, cov_inc, var_em, em_to_inc=None):
    """(w, log diag L) of readings y (n,) against predictions mean (k, n), in increments: the
    increments' covariance cov_inc (n, n) + G diag(var_em) G' (var_em (k, n) of the emulated
    coordinates, G = em_to_inc their map to increments; None: they are the increments). When
    every prediction has the same var_em (the fits' fixed emulator variance), one factorisation
    serves all k."""
    r = to_increments(y[None] - mean, [slice(None)])
    G = em_to_inc
    if np.all(var_em == var_em[:1]):
        L = np.linalg.cholesky(cov_inc + (np.diag(var_em[0]) if G is None else (G * var_em[0]) @ G.T))
        w = linalg.solve_triangular(L, r.T, lower=True).T
        return w, np.tile(np.log(np.diag(L)), (len(r), 1))
    S = cov_inc[None] + (var_em[:, :, None] * np.eye(len(y))[None] if G is None
                         else np.einsum("aj,kj,bj->kab", G, var_em, G))
    L = np.linalg.cholesky(S)
    w = np.linalg.solve(L, r[..., None])[..., 0]
    return w, np.log(np.diagonal(L, axis1=1, axis2=2))


def pointwise_loglik(w, logdiag, dof=None):
    """log density of each reading: of its innovation w (normal, or Student t with dof > 2
    scaled to unit variance: w = sqrt((dof - 2) / dof) T) less log diag L, the Jacobian."""
    if dof is None:
        return -0.5 * w ** 2 - logdiag - 0.5 * math.log(2 * math.pi)
    nu_s2 = dof * unit_t_scale2(dof)  # dof - 2
    const = special.gammaln((dof + 1) / 2) - special.gammaln(dof / 2) - 0.5 * math.log(nu_s2 * math.pi)
    return const - 0.5 * (dof + 1) * np.log1p(w ** 2 / nu_s2) - logdiag


class Likelihood:
    """The Gaussian likelihood of some tests of a dataset, given predictions of all its readings."""

    def __init__(self, dataset, noise, tests=None):
        self.dataset = dataset
        self.tests = list(tests or dataset.names)
        self.slices = dataset.slices()
        extra = getattr(noise, "extra_inc_var", {}) or {}
        self.fixed = {t.test: np.diag(t.sigma ** 2) + noise.cov_seed[t.test]
                      + (cumulative_covariance(extra[t.test]) if t.test in extra else 0.0) for t in dataset.tests}
        self.fixed_inc = {k: increment_covariance(v) for k, v in self.fixed.items()}
        coordinates = dataset.coordinates()
        self.coordinates = {t: coordinates.part(s) for t, s in self.slices.items()}
        self.em_to_inc = {t: None if c.is_increments() else Coordinates.increments([slice(0, c.n)]).matrix() @ c.inverse()
                          for t, c in self.coordinates.items()}
        self.dof = noise.dof

    def terms(self, mean, sd_em, test):
        """(innovations, log diag L) of one test, (k, n_test) each; sd_em of the emulated coordinates."""
        s = self.slices[test]
        t = self.dataset.by_name(test)
        return innovations(t.value, mean[:, s], self.fixed_inc[test], sd_em[:, s] ** 2, self.em_to_inc[test])

    def loglik(self, mean, sd_em):
        """Total log-likelihood over self.tests, (k,)."""
        mean, sd_em = np.atleast_2d(mean), np.atleast_2d(sd_em)
        out = np.zeros(len(mean))
        for a in range(0, len(mean), CHUNK):
            b = a + CHUNK
            for test in self.tests:
                w, ld = self.terms(mean[a:b], sd_em[a:b], test)
                out[a:b] += pointwise_loglik(w, ld, self.dof).sum(1)
        return out

    def covariance(self, sd_em, test):
        """Sigma of the readings of one test, sd_em (all readings') of the emulated coordinates."""
        M = self.coordinates[test].inverse()
        return self.fixed[test] + (M * sd_em[self.slices[test]] ** 2) @ M.T

    def marginal_sd(self, sd_em, test):
        """The s.d. of each reading (lab + seed + emulator)."""
        s = self.slices[test]
        return np.sqrt(np.diag(self.fixed[test]) + self.coordinates[test].readings_variance(sd_em[s] ** 2))


@dataclass
class Fit:
    u: np.ndarray        # unit inputs at the maximum (free and fixed)
    loglik: float


def _grid(lo, hi, n):
    axes = [np.linspace(a, b, n) for a, b in zip(lo, hi)]
    return np.array(np.meshgrid(*axes, indexing="ij")).reshape(len(lo), -1).T


def maximise(objective, d, fixed=None):
    """Maximise objective (k x d unit inputs -> k values) over [0, 1]^d with the inputs in
    `fixed` ({index: value}) held. Zoomed grid search."""
    fixed = dict(fixed or {})
    free = [i for i in range(d) if i not in fixed]
    base = np.array([fixed.get(i, 0.0) for i in range(d)], float)
    if not free:
        return Fit(base, float(objective(base[None])[0]))
    n = GRID.get(len(free), 5)
    lo, hi = np.zeros(len(free)), np.ones(len(free))
    best_u, best = None, -np.inf
    for _ in range(ZOOMS + 1):
        pts = _grid(lo, hi, n)
        U = np.tile(base, (len(pts), 1))
        U[:, free] = pts
        vals = objective(U)
        k = int(np.nanargmax(vals))
        if vals[k] > best:
            best, best_u = float(vals[k]), U[k].copy()
        step = (hi - lo) / (n - 1)
        centre = best_u[free]
        lo, hi = np.clip(centre - 2 * step, 0, 1), np.clip(centre + 2 * step, 0, 1)
    return Fit(best_u, best)


def fit(model, likelihood, fixed=None):
    """Maximum-likelihood unit inputs of a model (a Predictor) under `likelihood`."""
    def objective(U):
        m, s = model.predict(U)
        return likelihood.loglik(m, s)
    return maximise(objective, model.d, fixed)


@dataclass
class Predictor:
    """A model of all readings: predict(U) -> (mean readings, sd of the mean of each emulated
    coordinate) over unit inputs of size d."""
    name: str
    d: int
    predict: object


def additive_pair(a, b, p):
    """Two candidates at once, without DEM runs of both: m = m_a(theta, s_a) + m_b(theta, s_b) -
    m_a(theta, 0) (no interaction assumed; the report says so). Inputs: theta (p), s_a, s_b."""
    def predict(U):
        U = np.atleast_2d(U)
        null = np.hstack([U[:, :p], np.zeros((len(U), 1))])
        ma, sa = a.predict(U[:, :p + 1])
        mb, sb = b.predict(np.hstack([U[:, :p], U[:, p + 1:p + 2]]))
        m0, s0 = a.predict(null)
        return ma + mb - m0, np.sqrt(sa ** 2 + sb ** 2 + s0 ** 2)
    return Predictor(f"{a.name} + {b.name}", p + 2, predict)


@dataclass
class State:
    """A model at one input point, on every test of a dataset: mean, emulator s.d., innovations,
    pointwise log-likelihood and the marginal s.d. of each reading (lab + seed + emulator)."""
    u: np.ndarray
    mean: dict
    sd_em: dict
    w: dict
    pointwise: dict
    marginal_sd: dict

    def concat(self, field, tests):
        return np.concatenate([getattr(self, field)[t] for t in tests])

    def chi2(self, tests):
        return float(np.sum(self.concat("w", tests) ** 2))

    def loglik(self, tests):
        return float(np.sum(self.concat("pointwise", tests)))


def state_at(predict, u, likelihood):
    """predict: unit inputs (k x d) -> (mean, sd) over all readings; the State at u."""
    m, s = predict(np.asarray(u, float)[None])
    st = State(np.asarray(u, float), {}, {}, {}, {}, {})
    for test in likelihood.dataset.names:
        sl = likelihood.slices[test]
        w, ld = likelihood.terms(m, s, test)
        st.mean[test], st.sd_em[test], st.w[test] = m[0, sl], s[0, sl], w[0]
        st.pointwise[test] = pointwise_loglik(w[0], ld[0], likelihood.dof)
        st.marginal_sd[test] = likelihood.marginal_sd(s[0], test)
    return st
