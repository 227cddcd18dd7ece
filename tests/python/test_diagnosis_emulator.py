"""The GP emulator of the gap diagnosis (rockfill.diagnosis.model.emulator, docs/diagnosis.md):
its check on held-out runs, a refused length scale, several outputs, and the strength-scaled
noise for effects that act all or nothing."""
import json

import numpy as np
import pytest

from rockfill.diagnosis.model import emulator


def smooth(x):
    return np.sin(3 * x[:, 0]) + x[:, 1] ** 2


def test_emulator_of_a_smooth_noisy_function_passes_its_check(binomial_se):
    rng = np.random.default_rng(4)
    box = [(0.0, 1.0), (0.0, 2.0)]
    X, X_test = emulator.latin_hypercube(box, 60, seed=1), emulator.latin_hypercube(box, 200, seed=2)
    noise = 0.05  # like seed-to-seed scatter of the DEM
    em = emulator.GPEmulator(bounds=box).fit(X, smooth(X) + noise * rng.standard_normal(60))
    v = em.check(X_test, smooth(X_test) + noise * rng.standard_normal(200))
    # 200 held-out points: binomial s.e. of a 95 % coverage is 1.5 %.
    assert v.coverage_95 >= 0.95 - 4 * binomial_se(0.95, 200) and v.coverage_90 >= 0.90 - 4 * binomial_se(0.9, 200)
    assert abs(v.mean_z) < 0.3 and 0.7 < v.sd_z < 1.3
    assert em.noise_variance()[0] == pytest.approx(noise ** 2, rel=0.6)
    mean, std = em.predict(X_test[:5])
    _, latent = em.predict(X_test[:5], include_noise=False)
    assert mean.shape == std.shape == (5,) and np.all(latent < std)


def test_emulator_with_a_too_long_fixed_length_scale_is_refused():
    wiggly = lambda x: np.sin(25 * x[:, 0])  # noqa: E731
    X, X_test = emulator.latin_hypercube([(0, 1)], 30, seed=2), emulator.latin_hypercube([(0, 1)], 200, seed=3)
    em = emulator.GPEmulator(bounds=[(0, 1)], length_scale=2.0, noise_sd=1e-3).fit(X, wiggly(X))
    with pytest.raises(emulator.EmulatorInvalid, match=r"95 % interval covers"):
        em.check(X_test, wiggly(X_test))
    fitted = emulator.GPEmulator(bounds=[(0, 1)]).fit(X, wiggly(X))  # the same data, length scale fitted
    assert fitted.check(X_test, wiggly(X_test)).coverage_95 >= 0.9


def test_emulator_several_outputs_and_too_few_held_out_runs():
    box = [(0.0, 1.0), (0.0, 2.0)]
    X, X_test = emulator.latin_hypercube(box, 40, seed=5), emulator.latin_hypercube(box, 50, seed=6)
    Y = np.column_stack([smooth(X), 2 * X[:, 1] - X[:, 0]])
    em = emulator.GPEmulator(bounds=box, kernel="rbf", noise_sd=[1e-3, 1e-3]).fit(X, Y)
    mean, std = em.predict(X_test)
    assert mean.shape == std.shape == (50, 2)
    v = em.check(X_test, np.column_stack([smooth(X_test), 2 * X_test[:, 1] - X_test[:, 0]]))
    assert v.coverage_95_per_output.shape == (2,)
    json.dumps(v.summary())
    with pytest.raises(emulator.EmulatorInvalid, match="at least 10"):
        em.check(X_test[:5], mean[:5])


@pytest.mark.parametrize("seed", [1, 3, 5])
def test_strength_scaled_noise_averages_an_all_or_nothing_effect_instead_of_interpolating_it(seed, all_or_nothing):
    X, y = all_or_nothing(seed)
    box = [(0.0, 1.0)] * 2
    plain = emulator.GPEmulator(bounds=box, n_restarts=1, seed=0).fit(X, y)
    scaled = emulator.GPEmulator(bounds=box, n_restarts=1, seed=0, strength_noise=True).fit(X, y)
    # a homoscedastic nugget must fit the exact zeros at strength 0: each effect run its own bump
    assert plain.interpolating()[1] == [0]
    assert scaled.interpolating() == [[], []]
    assert scaled.gps[0].log_marginal_likelihood_value_ > plain.gps[0].log_marginal_likelihood_value_
    # the scatter goes to the noise that grows with the strength; the mean rises from 0
    assert scaled.strength_noise_variance()[0] > 5.0 ** 2 and plain.strength_noise_variance()[0] == 0.0
    mean, _ = scaled.predict(np.array([[0.5, 0.0], [0.5, 0.5], [0.5, 1.0]]), include_noise=False)
    assert abs(mean[0]) < 0.1 and mean[1] > 1.5 and mean[2] > 1.5


def test_strength_scaled_noise_kernel_is_diagonal_in_the_strength_with_its_log_gradient():
    k = emulator.StrengthScaledNoise(noise_level=0.3)
    U = np.array([[0.2, 0.0], [0.7, 0.5], [0.1, 1.0]])
    K, dK = k(U, eval_gradient=True)
    assert np.allclose(K, np.diag([0.0, 0.15, 0.3])) and np.allclose(k.diag(U), np.diag(K))
    h = 1e-6  # d K / d log(noise_level), as sklearn's optimiser expects
    numeric = (k.clone_with_theta(k.theta + h)(U) - k.clone_with_theta(k.theta - h)(U)) / (2 * h)
    assert np.allclose(dK[:, :, 0], numeric, atol=1e-8)
    assert np.all(k(U, U[:2]) == 0.0)  # between distinct runs: no correlation
