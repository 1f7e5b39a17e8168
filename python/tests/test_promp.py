"""ProMP: fitting, files, trajectories, sampling and conditioning, against the
command line built from the same workspace and against numpy recomputations."""

import json

import numpy as np
import pytest

import proguide
from conftest import LASA, read_csv_demos, read_json, run_cli


@pytest.mark.parametrize(
    "shape, flags, kwargs",
    [
        ("Angle", ["--basis", "10"], dict(n_basis=10)),
        (
            "Sshape",
            ["--basis", "7", "--steps", "50", "--width", "0.12", "--ridge", "1e-4"],
            dict(n_basis=7, steps=50, width=0.12, ridge=1e-4),
        ),
        ("GShape", ["--basis", "12", "--phase", "time"], dict(n_basis=12, phase="time")),
    ],
)
def test_fit_equals_the_command_line(tmp_path, shape, flags, kwargs):
    csv = LASA / f"{shape}.csv"
    cli_out = tmp_path / "cli.json"
    run_cli("fit", "--demos", csv, *flags, "-o", cli_out, "--quiet")
    names, demos, times = read_csv_demos(csv)
    assert len(demos) == 7 and demos[0].shape == (1000, 2)
    p = proguide.ProMP.fit(demos, times=times, dof_names=names, **kwargs)
    py_out = tmp_path / "py.json"
    p.save(py_out)
    # The same numbers, every one of them (the files round-trip exactly).
    assert read_json(py_out) == read_json(cli_out)
    assert json.loads(p.to_json()) == read_json(cli_out)


def test_fit_accepts_a_3d_array_and_ragged_lists():
    _, demos, _ = read_csv_demos(LASA / "Angle.csv")
    a = proguide.ProMP.fit(np.stack(demos), n_basis=8, steps=60)
    b = proguide.ProMP.fit(demos, n_basis=8, steps=60)
    assert np.array_equal(a.weight_mean, b.weight_mean)
    assert np.array_equal(a.weight_cov, b.weight_cov)
    # Demonstrations of different lengths are resampled to `steps`.
    c = proguide.ProMP.fit([demos[0][::2], demos[1], demos[2][:700]], n_basis=8, steps=60)
    assert c.steps == 60 and c.n_dims == 2 and c.n_weights == 16


def test_load_reads_the_command_line_file_exactly(tmp_path):
    out = tmp_path / "angle.json"
    run_cli("fit", "--demos", LASA / "Angle.csv", "--basis", "10", "-o", out, "--quiet")
    p = proguide.ProMP.load(out)
    doc = read_json(out)
    assert p.weight_mean.tolist() == doc["mean"]
    assert p.weight_cov.tolist() == doc["cov"]
    assert (p.n_dims, p.n_basis, p.steps) == (2, 10, 100)
    assert p.centers.tolist() == doc["basis"]["centers"] and p.width == doc["basis"]["width"]
    again = tmp_path / "again.json"
    p.save(again)
    assert read_json(again) == doc


def test_trajectories_match_numpy_recomputations():
    _, demos, _ = read_csv_demos(LASA / "CShape.csv")
    p = proguide.ProMP.fit(demos, n_basis=9, steps=40)
    D, N, T = p.n_dims, p.n_basis, p.steps
    # The basis, recomputed from its definition.
    z = np.linspace(0.0, 1.0, T)
    g = np.exp(-((z[:, None] - p.centers[None, :]) ** 2) / (2 * p.width**2))
    phi = g / g.sum(axis=1, keepdims=True)
    assert np.allclose(p.design(), phi, rtol=0, atol=1e-14)
    assert p.width == pytest.approx(0.7 / (N - 1), rel=1e-15)
    # Block design Psi (T D x D N), time-major rows.
    psi = np.zeros((T * D, D * N))
    for d in range(D):
        psi[d::D, d * N : (d + 1) * N] = phi
    mean = (psi @ p.weight_mean).reshape(T, D)
    cov = psi @ p.weight_cov @ psi.T
    scale = np.abs(cov).max()
    assert np.allclose(p.mean_trajectory(), mean, rtol=0, atol=1e-10 * np.abs(mean).max())
    assert np.allclose(p.cov_trajectory(order="time"), cov, rtol=0, atol=1e-12 * scale)
    assert np.allclose(p.var_trajectory(), np.diag(cov).reshape(T, D), rtol=0, atol=1e-12 * scale)
    # "dof" order: index d * T + t.
    perm = np.array([t * D + d for d in range(D) for t in range(T)])
    assert np.array_equal(p.cov_trajectory(), p.cov_trajectory("time")[np.ix_(perm, perm)])
    w = p.weight_mean + 0.1
    assert np.allclose(p.trajectory(w), (psi @ w).reshape(T, D), rtol=0, atol=1e-12)


def test_samples_are_the_command_lines_draws(tmp_path):
    f = tmp_path / "p.json"
    run_cli("fit", "--demos", LASA / "Line.csv", "--basis", "6", "--steps", "30", "-o", f, "--quiet")
    out = tmp_path / "s.csv"
    run_cli("sample", f, "--n", "4", "--seed", "7", "-o", out)
    _, cli, _ = read_csv_demos(out)
    p = proguide.ProMP.load(f)
    # The same weight draws: their trajectories one by one are the CSV's
    # numbers exactly (it prints shortest round-trip decimals).
    w = p.sample_weights(4, seed=7)
    assert np.array_equal(np.stack([p.trajectory(x) for x in w]), np.stack(cli))
    # sample_trajectories computes them in one matrix product: equal to rounding.
    s = p.sample_trajectories(4, seed=7)
    assert s.shape == (4, 30, 2)
    assert np.abs(s - np.stack(cli)).max() <= 1e-13 * np.abs(s).max()


def test_sample_moments_approach_the_distribution():
    _, demos, _ = read_csv_demos(LASA / "Angle.csv")
    p = proguide.ProMP.fit(demos, n_basis=6, steps=20)
    w = p.sample_weights(20000, seed=1)
    assert np.allclose(w.mean(axis=0), p.weight_mean, atol=0.05 * np.sqrt(p.weight_var.max()))
    c = np.cov(w.T, bias=True)
    assert np.abs(c - p.weight_cov).max() < 0.05 * np.abs(p.weight_cov).max()


def test_conditioning_equals_the_command_line(tmp_path):
    f = tmp_path / "p.json"
    run_cli("fit", "--demos", LASA / "Angle.csv", "--basis", "10", "-o", f, "--quiet")
    out = tmp_path / "c.json"
    run_cli("condition", f, "--phase", "0.5", "--point=-17,31", "--var", "1e-4", "-o", out)
    c = proguide.ProMP.load(f).condition_position([-17.0, 31.0], 0.5, y_cov=1e-4 * np.eye(2))
    assert json.loads(c.to_json()) == read_json(out)
    # The mean passes through the point, the variance there collapses to about y_cov.
    m = c.mean_trajectory()
    a = c.activations([0.5])[0]
    y = np.array([a @ c.weight_mean[:10], a @ c.weight_mean[10:]])
    assert np.allclose(y, [-17.0, 31.0], atol=1e-2)
    assert c.steps == 100 and m.shape == (100, 2)
    # t_max rescales the time: t = 1.5 of 3 is phase 0.5.
    c2 = proguide.ProMP.load(f).condition_position([-17.0, 31.0], 1.5, 1e-4 * np.eye(2), t_max=3.0)
    assert np.array_equal(c2.weight_mean, c.weight_mean)


def test_from_weight_distribution_round_trips():
    _, demos, _ = read_csv_demos(LASA / "Sine.csv")
    p = proguide.ProMP.fit(demos, n_basis=5, steps=25)
    q = proguide.ProMP.from_weight_distribution(p.weight_mean, p.weight_cov, n_basis=5, steps=25)
    assert q.to_json() == p.to_json()
    d = proguide.ProMP.from_weight_distribution(p.weight_mean, p.weight_var, 5, 25)
    assert d.is_diagonal and np.array_equal(d.weight_cov, np.diag(p.weight_var))
    # The diagonal ProMP's variance is phi^2 . var per DoF.
    phi = d.design()
    v = np.stack([phi**2 @ d.weight_var[:5], phi**2 @ d.weight_var[5:]], axis=1)
    assert np.allclose(d.var_trajectory(), v, rtol=1e-12)


def test_conditioning_argument_forms_give_the_same_numbers():
    # Float64 arrays and a float go straight to the native call; lists, ints,
    # other dtypes and views are converted first: the same numbers either way.
    _, demos, _ = read_csv_demos(LASA / "Angle.csv")
    p = proguide.ProMP.fit(demos, n_basis=8, steps=60)
    y = p.mean_trajectory()[20] + np.array([2.0, -1.0])
    c = np.array([[2e-2, 5e-3], [5e-3, 1e-2]])
    fast = p.condition_position(y, 0.25, y_cov=c)
    ys = np.stack([y, y])  # a strided view below
    for args in [
        (list(y), 0.25, c.tolist()),
        (y.astype(object), np.float64(0.25), c),
        (y.copy(), 0.25, np.asfortranarray(c)),
        (np.ascontiguousarray(ys.T)[:, 0], 0.25, c),  # the column view y
    ]:
        q = p.condition_position(*args)
        assert np.array_equal(q.weight_mean, fast.weight_mean)
        assert np.array_equal(q.weight_cov, fast.weight_cov)
    # An integer phase (1 = the end), and the default observation noise.
    assert np.array_equal(
        p.condition_position(y, 1).weight_mean, p.condition_position(list(y), 1.0, None).weight_mean
    )
    # A number as y_cov is that times the identity.
    assert np.array_equal(
        p.condition_position(y, 0.25, y_cov=0.02).weight_cov,
        p.condition_position(y, 0.25, y_cov=0.02 * np.eye(2)).weight_cov,
    )
    # The native result is the library's conditioning: the mean passes through y.
    a = fast.activations([0.25])[0]
    assert np.allclose([a @ fast.weight_mean[:8], a @ fast.weight_mean[8:]], y, atol=0.05)
    with pytest.raises(ValueError, match="y_mean"):
        p.condition_position(np.zeros((2, 2)), 0.5)
    with pytest.raises(TypeError, match="t"):
        p.condition_position(y, True)
