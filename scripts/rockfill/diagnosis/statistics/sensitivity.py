"""Sensitivity and testability (docs/diagnosis-statistics.md): variance-based global sensitivity
(Sobol first-order and total indices, Saltelli 2010 and Jansen 1999 estimators), a local
finite-difference sensitivity of a misfit, and the minimum detectable effect of a candidate."""
import functools
from dataclasses import dataclass

import numpy as np
from scipy import linalg, stats

from rockfill.diagnosis.statistics.hypothesis_tests import unit_t_scale2


# ---------------------------------------------------------------- Sobol indices
@dataclass
class SobolResult:
    """Indices per input (shape (d,), or (k, d) for k outputs) with bootstrap standard errors."""
    first: np.ndarray
    total: np.ndarray
    first_se: np.ndarray
    total_se: np.ndarray
    variance: np.ndarray
    evaluations: int


def _uniform_matrix(rng, n, lo, hi):
    return lo + (hi - lo) * rng.random((n, lo.size))


def _saltelli_design(A, B):
    """[A; B; A_B^(1); ...; A_B^(d)], A_B^(i) being A with its column i taken from B: one model call."""
    blocks = [A, B]
    for i in range(A.shape[1]):
        ABi = A.copy()
        ABi[:, i] = B[:, i]
        blocks.append(ABi)
    return np.vstack(blocks)


def _indices(fA, fB, fAB):
    """First-order (Saltelli 2010) and total (Jansen 1999) indices; fA, fB (n, k), fAB (d, n, k)."""
    variance = np.var(np.concatenate([fA, fB]), axis=0, ddof=1)
    if np.any(variance <= 0):
        raise ValueError("the model's output does not vary over the bounds: Sobol indices are undefined")
    first = np.mean(fB * (fAB - fA), axis=1) / variance
    total = 0.5 * np.mean((fA - fAB) ** 2, axis=1) / variance
    return first.T, total.T, variance  # (k, d), (k, d), (k,)


def sobol_indices(model, bounds, n, rng, n_bootstrap=200):
    """Sobol indices of model over independent uniform inputs on `bounds` ([(lo, hi)] * d).

    model maps an (m, d) array to m outputs ((m,) or (m, k)); it is called once with
    m = n (d + 2) rows. rng is a numpy Generator (seeded by the caller, for reproducibility).
    Standard errors: bootstrap over the n rows of the base samples."""
    lo, hi = (np.asarray(b, float) for b in zip(*bounds))
    d = lo.size
    A, B = _uniform_matrix(rng, n, lo, hi), _uniform_matrix(rng, n, lo, hi)
    y = np.asarray(model(_saltelli_design(A, B)), float)
    single = y.ndim == 1
    y = y.reshape(n * (d + 2), -1)
    fA, fB, fAB = y[:n], y[n:2 * n], y[2 * n:].reshape(d, n, -1)
    first, total, variance = _indices(fA, fB, fAB)
    boot = [_indices(fA[i], fB[i], fAB[:, i]) for i in (rng.integers(0, n, n) for _ in range(n_bootstrap))]
    first_se = np.std([b[0] for b in boot], axis=0, ddof=1)
    total_se = np.std([b[1] for b in boot], axis=0, ddof=1)
    out = (first, total, first_se, total_se)
    if single:
        out = tuple(a[0] for a in out)
        variance = variance[0]
    return SobolResult(*out, variance=variance, evaluations=n * (d + 2))


def ishigami(x, a=7.0, b=0.1):
    """The Ishigami function on [-pi, pi]^3, the usual test of Sobol estimators."""
    x = np.asarray(x, float)
    return np.sin(x[:, 0]) + a * np.sin(x[:, 1]) ** 2 + b * x[:, 2] ** 4 * np.sin(x[:, 0])


def ishigami_indices(a=7.0, b=0.1):
    """Analytic (first, total) Sobol indices of the Ishigami function, from its variance terms:
    V1 = (1 + b pi^4 / 5)^2 / 2, V2 = a^2 / 8, V3 = 0, V13 = 8 b^2 pi^8 / 225, V = V1 + V2 + V13."""
    v1 = 0.5 * (1 + b * np.pi ** 4 / 5) ** 2
    v2 = a ** 2 / 8
    v13 = 8 * b ** 2 * np.pi ** 8 / 225
    v = v1 + v2 + v13
    return np.array([v1, v2, 0.0]) / v, np.array([v1 + v13, v2, v13]) / v


# ---------------------------------------------------------------- local sensitivity
def local_sensitivity(misfit, theta, index, step=None, scheme="central"):
    """d misfit / d theta[index] by finite differences. step: None for 1e-3 |theta[index]| (give
    it where the parameter is 0). scheme 'forward' for a parameter on its lower bound (an effect
    at 0 cannot be evaluated below 0). Use it on an emulator's mean or with a step large against
    the DEM's seed noise: a noisy misfit has no small-step derivative."""
    theta = np.asarray(theta, float)
    if step is None:
        step = 1e-3 * abs(theta[index])
    if not step > 0:
        raise ValueError(f"parameter {index} is 0: give the finite-difference step")
    e = np.zeros_like(theta)
    e[index] = step
    if scheme == "central":
        return (misfit(theta + e) - misfit(theta - e)) / (2 * step)
    if scheme == "forward":
        return (misfit(theta + e) - misfit(theta)) / step
    raise ValueError(f"scheme {scheme!r}: 'central' or 'forward'")


def local_gradient(misfit, theta, steps=None, scheme="central"):
    """All the local sensitivities of misfit at theta (steps: one per parameter, or None)."""
    theta = np.asarray(theta, float)
    steps = [None] * theta.size if steps is None else steps
    return np.array([local_sensitivity(misfit, theta, i, s, scheme) for i, s in enumerate(steps)])


# ---------------------------------------------------------------- minimum detectable effect
PROJECTION_RTOL = 1e-9
def detection_threshold(alpha=0.05, power=0.8):
    """z_(1-alpha) + z_(power): the number of standard errors an effect must shift the observables
    by to be found with probability `power` by a one-sided level-alpha test (the boundary LRT
    rejects when sqrt(Lambda) > z_(1-alpha))."""
    if not (0 < alpha < 0.5 and 0 < power < 1):
        raise ValueError(f"alpha = {alpha}, power = {power}: need 0 < alpha < 0.5 and 0 < power < 1")
    return float(stats.norm.ppf(1 - alpha) + stats.norm.ppf(power))


def _whitener(cov):
    """The lower Cholesky factor L of the residual covariance (a vector: the variances)."""
    cov = np.asarray(cov, float)
    cov = np.diag(cov) if cov.ndim == 1 else cov
    try:
        return linalg.cholesky(cov, lower=True)
    except linalg.LinAlgError:
        raise ValueError("the residual covariance is not positive definite") from None


# The expected Lambda of a shift u of the innovations is sum_i 2 KL(u_i): under normal innovations
# u_i^2; under unit-variance Student t it grows like u_i^2 (ν+1)ν/((ν+3)(ν-2)) for small u_i (the
# t's Fisher information) and only like 2 (ν+1) ln|u_i| for large ones (a reading far out gains
# little from being brought in). Tabulated on |u| in [SEPARATION_LO, SEPARATION_HI]. Testability
# takes the smaller of the t's and the normal's: the t is chosen to bound the influence of a
# packing outside the noise model, not as a claim that the innovations carry more information
# than normal ones would.
SEPARATION_LO, SEPARATION_HI, SEPARATION_POINTS, SEPARATION_QUADRATURE = 1e-3, 1e4, 281, 40_000


def t_fisher_information(dof):
    """Fisher information of the location of a unit-variance Student t: (ν+1)ν / ((ν+3)(ν-2))."""
    return (dof + 1) / ((dof + 3) * unit_t_scale2(dof))


@functools.lru_cache(maxsize=16)
def _t_separation_table(dof):
    """(ln |u|, ln 2 KL(u)) on a geometric grid: KL between unit-variance t_dof densities a shift
    u apart, by the midpoint rule in the t's probability scale (x = s t_dof^-1(p))."""
    nu_s2 = dof * unit_t_scale2(dof)
    x = np.sqrt(unit_t_scale2(dof)) * stats.t.ppf((np.arange(SEPARATION_QUADRATURE) + 0.5) / SEPARATION_QUADRATURE, dof)
    u = np.geomspace(SEPARATION_LO, SEPARATION_HI, SEPARATION_POINTS)
    kl = [0.5 * (dof + 1) * np.mean(np.log1p((x + a) ** 2 / nu_s2) - np.log1p(x ** 2 / nu_s2)) for a in u]
    return np.log(u), np.log(2 * np.array(kl))


def kl_separation2(u, dof=None):
    """2 KL, elementwise, between the density of an innovation and the same density shifted by u:
    the expected contribution of a reading to the LRT statistic Lambda when the true mean lies u
    innovation s.d. from the tested one. u^2 under normal innovations (dof None); under the
    Student likelihood (dof > 2), tabulated (_t_separation_table), the Fisher information times
    u^2 below |u| = 1e-3 and 2 (dof + 1) ln|u| growth above 1e4."""
    a = np.abs(np.asarray(u, float))
    if dof is None:
        return a ** 2
    log_u, log_g = _t_separation_table(float(dof))
    out = np.exp(np.interp(np.log(np.clip(a, SEPARATION_LO, SEPARATION_HI)), log_u, log_g))
    out = np.where(a < SEPARATION_LO, t_fisher_information(dof) * a ** 2, out)
    far = a > SEPARATION_HI
    if np.any(far):
        out = np.where(far, np.exp(log_g[-1]) + 2 * (dof + 1) * np.log(np.maximum(a, SEPARATION_HI) / SEPARATION_HI), out)
    return out


def separation2(u, dof=None):
    """What a reading shifted by u innovation s.d. adds to the squared shift of testability:
    min(u^2, kl_separation2(u, dof)), the expected Lambda under the Student likelihood where that
    is smaller than the normal's (a reading far out), never larger (the t's Fisher information,
    up to 1.43 u^2 at dof 4, is not counted); u^2 under the normal."""
    u2 = np.square(np.asarray(u, float))
    return u2 if dof is None else np.minimum(u2, kl_separation2(u, dof))


def separation_norm(u, dof=None):
    """sqrt(sum separation2(u, dof)) of whitened shifts u: their size in the LRT's standard errors
    (the Euclidean norm under the normal)."""
    return float(np.sqrt(np.sum(separation2(u, dof))))


def shift_in_standard_errors(shift, cov, nuisance_jacobian=None, dof=None):
    """The predicted shift of the observables in the LRT's standard errors: sqrt(sum_i
    separation2(u_i, dof)) of the whitened shift u = L^-1 delta (Sigma = L L'), i.e. sqrt of the
    expected Lambda (capped at the normal's); sqrt(delta' Sigma^-1 delta) under normal
    innovations. With nuisance_jacobian (n x p, d observables / d calibration parameters), the
    part of the shift that a refit of those parameters can absorb is projected out first
    (Sigma^-1-weighted), so an effect the calibration can mimic counts as undetectable."""
    L = _whitener(cov)
    u = linalg.solve_triangular(L, np.asarray(shift, float), lower=True)
    if nuisance_jacobian is not None:
        A = linalg.solve_triangular(L, np.asarray(nuisance_jacobian, float).reshape(u.size, -1), lower=True)
        kept = u - A @ np.linalg.lstsq(A, u, rcond=None)[0]
        # What is left of a shift lying inside the nuisance span is round-off, not a detectable effect.
        u = kept if np.linalg.norm(kept) > PROJECTION_RTOL * np.linalg.norm(u) else np.zeros_like(u)
    return separation_norm(u, dof)


def linear_minimum_detectable_effect(jacobian, cov, alpha=0.05, power=0.8, nuisance_jacobian=None):
    """MDE of an effect whose shift is linear, delta = psi * jacobian, under normal innovations:
    psi_min = (z_(1-alpha) + z_(power)) / sqrt(j' Sigma^-1 j) (with nuisance directions removed);
    inf when the effect moves nothing the test can see (not testable)."""
    per_unit = shift_in_standard_errors(jacobian, cov, nuisance_jacobian)
    return detection_threshold(alpha, power) / per_unit if per_unit > 0 else float("inf")


def minimum_detectable_effect(shift, cov, upper, alpha=0.05, power=0.8, nuisance_jacobian=None, grid=64, tol=1e-3,
                              dof=None):
    """The smallest psi in (0, upper] whose predicted shift(psi) of the observables (shift: psi ->
    vector, e.g. emulator mean at psi minus at 0) reaches z_(1-alpha) + z_(power) standard errors
    under the residual covariance and the innovations' density (dof; shift_in_standard_errors). A
    grid scan finds the first crossing (the shift need not be monotone), bisection refines it to
    tol * upper. inf if never reached: 'not testable' up to
    `upper`, which is not the same as 'absent'."""
    target = detection_threshold(alpha, power)

    def seen(psi):
        return shift_in_standard_errors(shift(psi), cov, nuisance_jacobian, dof) >= target

    psis = np.linspace(upper / grid, upper, grid)
    first = next((i for i, psi in enumerate(psis) if seen(psi)), None)
    if first is None:
        return float("inf")
    lo, hi = (psis[first - 1] if first else 0.0), psis[first]
    while hi - lo > tol * upper:
        mid = 0.5 * (lo + hi)
        lo, hi = (lo, mid) if seen(mid) else (mid, hi)
    return float(hi)
