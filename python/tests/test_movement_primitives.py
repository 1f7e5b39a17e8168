"""Against movement_primitives 0.9.1 (pip movement-primitives==0.9.1): with
the same basis and weight distribution, the same trajectories, variances,
covariances and conditionings to 1e-10.

movement_primitives fixes its basis by the number of weights per DoF: centers
``linspace(0, 1, N)`` (ours too) and Gaussians of variance
``h = -1 / (8 N^2 ln 0.7)``; ours take a width, so we build ours with
``width = sqrt(h)`` (``proguide.movement_primitives_width``) and hand our
weight distribution to theirs with ``from_weight_distribution``. Both order
the weights DoF-major.
"""

import math

import numpy as np
import pytest

import proguide
from conftest import LASA, read_csv_demos

import movement_primitives
from movement_primitives.promp import ProMP as MPProMP


def close(a, b, tol=1e-10):
    """|a - b| <= tol * max(1, max |b|), elementwise."""
    a, b = np.asarray(a), np.asarray(b)
    assert a.shape == b.shape, (a.shape, b.shape)
    scale = max(1.0, float(np.abs(b).max()))
    err = float(np.abs(a - b).max())
    assert err <= tol * scale, f"max error {err:.3e} (scale {scale:.3e})"
    return err


def test_the_version_compared_is_0_9_1():
    assert movement_primitives.__version__ == "0.9.1"


def test_their_width():
    for n in (2, 5, 10, 17):
        h = -1.0 / (8.0 * n**2 * np.log(0.7))
        assert proguide.movement_primitives_width(n) == pytest.approx(math.sqrt(h), rel=1e-15)


def pair(shape="Angle", n_basis=10, steps=100):
    _, demos, _ = read_csv_demos(LASA / f"{shape}.csv")
    ours = proguide.ProMP.fit(
        demos, n_basis=n_basis, steps=steps, width=proguide.movement_primitives_width(n_basis)
    )
    theirs = MPProMP(n_dims=ours.n_dims, n_weights_per_dim=n_basis)
    theirs.from_weight_distribution(ours.weight_mean.copy(), ours.weight_cov.copy())
    return ours, theirs, np.linspace(0.0, 1.0, steps)


@pytest.mark.parametrize("shape, n_basis, steps", [("Angle", 10, 100), ("WShape", 15, 150), ("heee", 6, 50)])
def test_trajectories_equal_theirs(shape, n_basis, steps):
    ours, theirs, T = pair(shape, n_basis, steps)
    close(ours.design().T, theirs._rbfs_1d_sequence(T.copy()))
    close(ours.mean_trajectory(), theirs.mean_trajectory(T.copy()))
    close(ours.var_trajectory(), theirs.var_trajectory(T.copy()))
    close(ours.cov_trajectory(), theirs.cov_trajectory(T.copy()))
    w = ours.weight_mean * 1.1 - 0.3
    close(ours.trajectory(w), theirs.trajectory_from_weights(T.copy(), w))


@pytest.mark.parametrize("t", [0.0, 0.37, 0.5, 1.0])
def test_conditioning_equals_theirs(t):
    ours, theirs, T = pair()
    y = ours.mean_trajectory()[int(round(t * 99))] + np.array([1.5, -2.0])
    for y_cov in (np.diag([1e-2, 4e-2]), np.array([[0.5, 0.1], [0.1, 0.3]]), np.zeros((2, 2))):
        a = ours.condition_position(y, t, y_cov=y_cov)
        b = theirs.condition_position(y, y_cov=y_cov, t=t, t_max=1.0)
        close(a.weight_mean, b.weight_mean)
        close(a.weight_cov, b.weight_cov)
        close(a.mean_trajectory(), b.mean_trajectory(T.copy()))
        close(a.var_trajectory(), b.var_trajectory(T.copy()))


def test_via_points_in_sequence_equal_theirs():
    # (Their `via_points` helper takes one value per via point, a 1-DoF
    # ProMP; for 2 DoFs both sides condition one point after the other.)
    ours, theirs, T = pair("Sshape")
    ts = np.array([0.2, 0.6, 0.9])
    ys = np.array([[-20.0, 10.0], [-5.0, 3.0], [0.0, 0.5]])
    covs = np.array([np.eye(2) * 1e-2] * 3)
    a, b = ours, theirs
    for t, y, c in zip(ts, ys, covs):
        a = a.condition_position(y, t, y_cov=c)
        b = b.condition_position(y, y_cov=c, t=t)
    close(a.weight_mean, b.weight_mean)
    close(a.weight_cov, b.weight_cov)
    close(a.mean_trajectory(), b.mean_trajectory(T.copy()))


def test_their_per_demonstration_ridge_regression_gives_our_fit():
    # The fit of the benchmark: their `weights` per demonstration (a pinv of
    # Phi^T Phi + lambda I) on the demonstrations at their own 1000 samples,
    # then mean and MLE covariance; ours with steps = 1000 (no resampling).
    _, demos, _ = read_csv_demos(LASA / "Angle.csv")
    n, lam = 10, 1e-6
    ours = proguide.ProMP.fit(
        demos, n_basis=n, steps=1000, width=proguide.movement_primitives_width(n), ridge=lam
    )
    theirs = MPProMP(n_dims=2, n_weights_per_dim=n)
    T = np.linspace(0.0, 1.0, 1000)
    ws = np.array([theirs.weights(T.copy(), y, lmbda=lam) for y in demos])
    close(ours.weight_mean, ws.mean(axis=0), tol=1e-9)
    close(ours.weight_cov, np.cov(ws.T, bias=True), tol=1e-9)
