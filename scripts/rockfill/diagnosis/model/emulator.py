"""A Gaussian-process emulator of the DEM over its parameters (docs/diagnosis-statistics.md),
validated on held-out runs before use: an emulator whose intervals do not cover invalidates
everything computed from it, so check() raises EmulatorInvalid and callers stop.

Each output (a reading of a curve, a segment statistic) is an independent GP: ConstantKernel x
(Matern or RBF with one length scale per input) + WhiteKernel (the seed-to-seed noise), for a
candidate's emulator + StrengthScaledNoise (the scatter its effect adds), on inputs scaled to the
unit box and outputs standardised to mean 0, s.d. 1. Correlations between outputs
are not modelled (a PCA basis of the curve would be the next step)."""
import warnings
from dataclasses import dataclass

import numpy as np
from scipy.stats import qmc
from sklearn.exceptions import ConvergenceWarning
from sklearn.gaussian_process import GaussianProcessRegressor
from sklearn.gaussian_process.kernels import RBF, ConstantKernel, Hyperparameter, Kernel, Matern, WhiteKernel

from rockfill.diagnosis.statistics.residuals import interval_coverage

AMPLITUDE_BOUNDS = (1e-2, 1e3)     # signal variance, in standardised output units
LENGTH_SCALE_BOUNDS = (1e-2, 1e2)  # in the unit box
NOISE_BOUNDS = (1e-8, 1.0)         # nugget variance, in standardised output units


class StrengthScaledNoise(Kernel):
    """White noise whose variance grows in proportion to the last input (a candidate's strength in
    the unit box): the run-to-run scatter that an effect brings and the base does not, such as a
    collapse on flooding that one packing has and the next has not. Zero at strength 0, where the
    runs are the base's, so that the base runs' exact readings there do not force the GP to
    interpolate the effect's scatter instead of averaging it."""

    def __init__(self, noise_level=0.1, noise_level_bounds=(1e-8, 10.0)):
        self.noise_level = noise_level
        self.noise_level_bounds = noise_level_bounds

    @property
    def hyperparameter_noise_level(self):
        return Hyperparameter("noise_level", "numeric", self.noise_level_bounds)

    def _weight(self, X):
        return np.maximum(np.atleast_2d(X)[:, -1], 0.0)

    def __call__(self, X, Y=None, eval_gradient=False):
        if Y is not None:
            if eval_gradient:
                raise ValueError("gradient only when Y is None")
            return np.zeros((np.atleast_2d(X).shape[0], np.atleast_2d(Y).shape[0]))
        K = np.diag(self.noise_level * self._weight(X))
        if not eval_gradient:
            return K
        if self.hyperparameter_noise_level.fixed:
            return K, np.empty((K.shape[0], K.shape[0], 0))
        return K, K[:, :, None]  # d K / d log(noise_level)

    def diag(self, X):
        return self.noise_level * self._weight(X)

    def is_stationary(self):
        return False

    def __repr__(self):
        return f"StrengthScaledNoise(noise_level={self.noise_level:.3g})"


def _parts(kernel):
    """The leaves of a sum/product kernel."""
    if hasattr(kernel, "k1"):
        return _parts(kernel.k1) + _parts(kernel.k2)
    return [kernel]


def _noise_diag(kernel, U):
    """The variance of the white-noise parts of a fitted kernel at U (what a new run adds to the
    mean response's)."""
    return sum(k.diag(U) for k in _parts(kernel) if isinstance(k, (WhiteKernel, StrengthScaledNoise)))


def _median_gap(values):
    """The median gap between neighbouring distinct values (0 for a constant input)."""
    distinct = np.unique(values)
    return float(np.median(np.diff(distinct))) if distinct.size > 1 else 0.0


class EmulatorInvalid(RuntimeError):
    """The emulator failed its held-out validation: do not use it."""


@dataclass
class EmulatorValidation:
    """Held-out validation: interval coverage (pooled over outputs, and per output) and a summary
    of the standardised errors z = (y - mean) / std, which should look like N(0, 1)."""
    n_points: int
    coverage_90: float
    coverage_95: float
    coverage_90_per_output: np.ndarray
    coverage_95_per_output: np.ndarray
    mean_z: float
    sd_z: float
    max_abs_z: float
    share_abs_z_over_2: float  # about 0.046 for N(0, 1)
    rmse_per_output: np.ndarray
    # per input, the outputs whose fitted length scale in it is shorter than half the gap between
    # neighbouring runs: there the GP interpolates its runs (each run its own bump) instead of
    # finding a trend; coverage can still pass, the intervals between runs being as wide as their spread
    interpolating: list = None

    def summary(self):
        """A JSON-friendly dict (for report.json)."""
        return {k: (v.tolist() if isinstance(v, np.ndarray) else v) for k, v in self.__dict__.items()}


def _coverage_per_output(Y, mean, std, level):
    return np.array([interval_coverage(Y[:, k], mean[:, k], std[:, k], level) for k in range(Y.shape[1])])


def latin_hypercube(bounds, n, seed):
    """n points of a Latin hypercube design in bounds ([(lo, hi)] * d)."""
    lo, hi = (np.asarray(b, float) for b in zip(*bounds))
    return qmc.scale(qmc.LatinHypercube(d=lo.size, seed=seed).random(n), lo, hi)


class GPEmulator:
    """fit(X, Y) on DEM runs, predict(X) -> (mean, std), check(X_held_out, Y_held_out).

    bounds: [(lo, hi)] per input, mapped to [0, 1] (default: the training data's range).
    kernel: 'matern' (nu) or 'rbf'. length_scale (unit-box units) fixes the length scales
    instead of fitting them; noise_sd (output units, e.g. the seed-to-seed s.d. measured on
    replicate packings) fixes the nugget instead of fitting it. strength_noise: the last input is
    a candidate's strength, and the runs' scatter may grow with it (StrengthScaledNoise)."""

    def __init__(self, bounds=None, kernel="matern", nu=2.5, length_scale=None, noise_sd=None, n_restarts=3, seed=0,
                 strength_noise=False):
        if kernel not in ("matern", "rbf"):
            raise ValueError(f"kernel {kernel!r}: 'matern' or 'rbf'")
        self.bounds, self.kernel, self.nu, self.strength_noise = bounds, kernel, nu, strength_noise
        self.length_scale, self.noise_sd = length_scale, noise_sd
        self.n_restarts, self.seed = n_restarts, seed
        self.gps = []

    # ---------------------------------------------------------------- scaling
    def _unit(self, X):
        X = np.asarray(X, float).reshape(-1, self._lo.size)
        return (X - self._lo) / (self._hi - self._lo)

    def _set_scaling(self, X, Y):
        lo, hi = (np.asarray(b, float) for b in zip(*self.bounds)) if self.bounds else (X.min(0), X.max(0))
        if np.any(hi <= lo):
            raise ValueError("an input has no range (bounds or training data): drop it or give bounds")
        self._lo, self._hi = lo, hi
        self.y_mean = Y.mean(0)
        sd = Y.std(0)
        self.y_sd = np.where(sd > 0, sd, 1.0)  # a constant output stays constant

    # ---------------------------------------------------------------- the GP
    def _make_kernel(self, d, output):
        fixed_ls = self.length_scale is not None
        ls = np.broadcast_to(np.asarray(self.length_scale if fixed_ls else 0.5, float), (d,)).copy()
        ls_bounds = "fixed" if fixed_ls else LENGTH_SCALE_BOUNDS
        shape = Matern(ls, ls_bounds, nu=self.nu) if self.kernel == "matern" else RBF(ls, ls_bounds)
        if self.noise_sd is None:
            noise = WhiteKernel(1e-3, NOISE_BOUNDS)
        else:
            sd = np.broadcast_to(np.asarray(self.noise_sd, float), self.y_sd.shape)[output]
            noise = WhiteKernel(max((sd / self.y_sd[output]) ** 2, NOISE_BOUNDS[0]), "fixed")
        kernel = ConstantKernel(1.0, AMPLITUDE_BOUNDS) * shape + noise
        return kernel + StrengthScaledNoise() if self.strength_noise else kernel

    def fit(self, X, Y):
        X = np.asarray(X, float)
        Y = np.asarray(Y, float)
        self._single = Y.ndim == 1
        Y = Y.reshape(len(X), -1)
        if len(X) < 2 or X.ndim != 2:
            raise ValueError("fit needs an (n, d) input array with n >= 2")
        self._set_scaling(X, Y)
        U, Z = self._unit(X), (Y - self.y_mean) / self.y_sd
        self._gap = np.array([_median_gap(u) for u in U.T])
        self.gps = []
        for k in range(Z.shape[1]):
            gp = GaussianProcessRegressor(self._make_kernel(X.shape[1], k), alpha=1e-10, normalize_y=False,
                                          n_restarts_optimizer=self.n_restarts, random_state=self.seed)
            with warnings.catch_warnings():  # a length scale at its bound is reported by validation, not here
                warnings.simplefilter("ignore", ConvergenceWarning)
                gp.fit(U, Z[:, k])
            self.gps.append(gp)
        return self

    def length_scales(self):
        """The fitted length scales, (n_outputs, n_inputs), in unit-box units."""
        return np.array([np.broadcast_to(next(k.length_scale for k in _parts(gp.kernel_) if isinstance(k, (Matern, RBF))),
                                         (self._lo.size,)) for gp in self.gps])

    def mean_standardised(self, U):
        """The posterior means of every output at unit-box inputs U, in standardised units: K(U, X) alpha
        per GP, what sklearn's predict computes for the mean (without its variance work)."""
        U = np.atleast_2d(np.asarray(U, float))
        return np.column_stack([gp.kernel_(U, gp.X_train_) @ gp.alpha_ for gp in self.gps])

    def signal_share(self):
        """Per output, the share of the fitted kernel's variance that is signal (the amplitude
        against amplitude + the noise terms at the top of the inputs)."""
        out = []
        for gp in self.gps:
            parts = _parts(gp.kernel_)
            amp = sum(k.constant_value for k in parts if isinstance(k, ConstantKernel))
            noise = float(_noise_diag(gp.kernel_, np.ones((1, self._lo.size)))[0])
            out.append(amp / (amp + noise) if amp + noise > 0 else 0.0)
        return np.array(out)

    def interpolating(self):
        """Per input, the outputs whose fitted length scale in it is under half the median gap
        between neighbouring training values of that input (neighbouring runs then correlate by
        < 0.14 in the Matern 5/2: each run is its own bump) while the signal carries most of the
        output's variance (signal_share > 0.5: a short length scale under a nugget that dominates
        leaves the mean flat, which is not interpolation); empty lists when the length scales are
        fixed."""
        if self.length_scale is not None:
            return [[] for _ in range(self._lo.size)]
        short = (self.length_scales() < 0.5 * self._gap[None]) & (self.signal_share() > 0.5)[:, None]
        return [np.flatnonzero(short[:, j]).tolist() for j in range(self._lo.size)]

    def noise_variance(self):
        """The fitted nugget variance of each output, in output units squared."""
        return np.array([next(k.noise_level for k in _parts(gp.kernel_) if isinstance(k, WhiteKernel))
                         for gp in self.gps]) * self.y_sd ** 2

    def strength_noise_variance(self):
        """The scatter variance that the strength adds at the top of its range (StrengthScaledNoise),
        in output units squared; zeros without strength_noise."""
        return np.array([sum(k.noise_level for k in _parts(gp.kernel_) if isinstance(k, StrengthScaledNoise))
                         for gp in self.gps]) * self.y_sd ** 2

    def predict(self, X, include_noise=True):
        """(mean, std) at X, in output units. include_noise: the s.d. of a new DEM run (seed noise
        included, what held-out runs are compared with); False: of the mean response only."""
        if not self.gps:
            raise RuntimeError("the emulator is not fitted")
        U = self._unit(X)
        mean, var = np.empty((len(U), len(self.gps))), np.empty((len(U), len(self.gps)))
        for k, gp in enumerate(self.gps):
            m, s = gp.predict(U, return_std=True)
            v = s ** 2 - (0.0 if include_noise else _noise_diag(gp.kernel_, U))
            mean[:, k], var[:, k] = m, np.maximum(v, 0.0)
        mean = mean * self.y_sd + self.y_mean
        std = np.sqrt(var) * self.y_sd
        return (mean[:, 0], std[:, 0]) if self._single else (mean, std)

    # ---------------------------------------------------------------- validation
    def validate(self, X, Y):
        """Coverage of the nominal 90 % and 95 % intervals and standardised errors on held-out runs."""
        mean, std = self.predict(X)
        return validation_of(Y, mean, std, self.interpolating())

    def check(self, X, Y, min_coverage_95=0.80, min_coverage_90=0.70, min_points=10):
        """validate() on held-out runs, raising EmulatorInvalid when the intervals cover too little
        (pooled over outputs) or when there are too few held-out runs to tell."""
        require_points(len(X), min_points)
        return accept(self.validate(X, Y), min_coverage_95, min_coverage_90)


def validation_of(Y, mean, std, interpolating=None):
    """The EmulatorValidation of predictions (mean, std of a new run) against held-out runs Y."""
    Y = np.asarray(Y, float).reshape(np.shape(mean))
    Y2, m2, s2 = (np.asarray(a, float).reshape(len(Y), -1) for a in (Y, mean, std))
    z = (Y2 - m2) / np.where(s2 > 0, s2, np.finfo(float).tiny)
    return EmulatorValidation(
        n_points=len(Y2), coverage_90=interval_coverage(Y2, m2, s2, 0.90),
        coverage_95=interval_coverage(Y2, m2, s2, 0.95),
        coverage_90_per_output=_coverage_per_output(Y2, m2, s2, 0.90),
        coverage_95_per_output=_coverage_per_output(Y2, m2, s2, 0.95),
        mean_z=float(np.mean(z)), sd_z=float(np.std(z, ddof=1)) if z.size > 1 else float("nan"),
        max_abs_z=float(np.max(np.abs(z))), share_abs_z_over_2=float(np.mean(np.abs(z) > 2)),
        rmse_per_output=np.sqrt(np.mean((Y2 - m2) ** 2, axis=0)), interpolating=interpolating)


def require_points(n, min_points=10):
    if n < min_points:
        raise EmulatorInvalid(f"{n} held-out runs: at least {min_points} are needed to validate the emulator")


def accept(v, min_coverage_95=0.80, min_coverage_90=0.70):
    """v (an EmulatorValidation) if its pooled coverage passes, else EmulatorInvalid."""
    failures = [f"nominal {name} interval covers {cov:.0%} of {v.n_points} held-out runs (< {lim:.0%})"
                for name, cov, lim in (("95 %", v.coverage_95, min_coverage_95), ("90 %", v.coverage_90, min_coverage_90))
                if cov < lim]
    if failures:
        raise EmulatorInvalid("emulator refused: " + "; ".join(failures)
                              + f" (standardised errors: mean {v.mean_z:.2f}, s.d. {v.sd_z:.2f}, max |z| {v.max_abs_z:.1f})")
    return v
