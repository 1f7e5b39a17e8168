"""optimize: built-in objectives against the command line, Python objectives
against built-in ones computing the same cost, batching, the GIL, errors."""

import threading

import numpy as np
import pytest

import proguide
from proguide import objectives as O
from conftest import LASA, read_csv_demos, read_json, run_cli


@pytest.fixture(scope="module")
def angle():
    _, demos, _ = read_csv_demos(LASA / "Angle.csv")
    return proguide.ProMP.fit(demos, n_basis=10, steps=100)


TASK = """steps = 100
beta = 2.0
max_iterations = 40
[[objective]]
kind = "start"
point = [-40.0, 0.0]
[[objective]]
kind = "via"
point = [-20.0, 20.0]
add = [{ kind = "length", weight = 0.01 }]
[[objective]]
kind = "end"
point = [0.0, 0.0]
"""


def test_built_in_objectives_equal_the_command_line(tmp_path, angle):
    f = tmp_path / "p.json"
    angle.save(f)
    (tmp_path / "task.toml").write_text(TASK)
    out = tmp_path / "r.json"
    run_cli("optimize", f, "--task", tmp_path / "task.toml", "--seed", "3", "-o", out, "--quiet")
    cli = read_json(out)
    objs = [
        O.Start([-40.0, 0.0]),
        O.Via([-20.0, 20.0]).plus(0.01, O.Length()),
        {"kind": "end", "point": [0.0, 0.0]},
    ]
    r = proguide.optimize(angle, objs, beta=2.0, iterations=40, seed=3)
    assert r.names == ("start", "via", "end")
    assert r.iterations == cli["iterations"]
    assert r.converged == (cli["stopped"] == "converged")
    p = r.promp
    assert p.is_diagonal
    assert p.weight_mean.tolist() == cli["promp"]["mean"]
    assert p.weight_var.tolist() == cli["promp"]["var"]
    trace = np.array([[row["objectives"][n] for n in r.names] for row in cli["trace"]])
    assert np.array_equal(r.trace, trace)
    trace_mean = np.array([[row["mean_trajectory_objectives"][n] for n in r.names] for row in cli["trace"]])
    assert np.array_equal(r.trace_mean, trace_mean)


def end_cost(point):
    p = np.asarray(point)

    def end(tr):
        return np.sqrt(((tr[:, -1, :] - p) ** 2).sum(axis=1))

    return end


def length_cost(tr):
    return np.sqrt((np.diff(tr, axis=1) ** 2).sum(axis=2)).sum(axis=1)


@pytest.mark.parametrize("algo", ["pro", "rwr", "rwpo"])
def test_python_objective_gives_the_built_in_result(angle, algo):
    kw = dict(algo=algo, beta=5.0, iterations=30, seed=11)
    goal = [-5.0, 10.0]
    # (RWPO learns its relevance with 10 000 evaluations of every objective
    # per objective: one objective keeps the test short.)
    builtin = [O.End(goal).plus(0.01, O.Length()), O.Length()]

    def end_and_length(tr):
        return end_cost(goal)(tr) + 0.01 * length_cost(tr)

    python = [end_and_length, length_cost]
    k = 1 if algo == "rwpo" else 2
    a = proguide.optimize(angle, builtin[:k], **kw)
    b = proguide.optimize(angle, python[:k], **kw)
    assert b.names == ("end_and_length", "length_cost")[:k]
    assert a.iterations == b.iterations
    # The costs agree to rounding (the built-in kernels sum in another
    # order), so the runs agree to rounding too.
    scale = np.abs(a.promp.weight_mean).max()
    assert np.abs(a.promp.weight_mean - b.promp.weight_mean).max() <= 1e-9 * scale
    assert np.allclose(a.promp.weight_var, b.promp.weight_var, rtol=1e-7, atol=0)
    assert np.allclose(a.trace, b.trace, rtol=1e-9, atol=1e-12)
    assert np.allclose(a.trace_mean, b.trace_mean, rtol=1e-9, atol=1e-12)
    # And the optimization did something: the end moved towards the target
    # (RWPO, whose relevance is learned once, barely moves in 30 iterations).
    before = np.linalg.norm(angle.mean_trajectory()[-1] - goal)
    after = np.linalg.norm(b.promp.mean_trajectory()[-1] - goal)
    assert after < (0.5 if algo != "rwpo" else 1.0) * before


def test_mixing_built_in_and_python_objectives(angle):
    a = proguide.optimize(angle, [O.Start([-40.0, 0.0]), O.End([0.0, 0.0])], beta=2.0, iterations=25, seed=5)
    b = proguide.optimize(
        angle, [O.Start([-40.0, 0.0]), O.Custom(end_cost([0.0, 0.0]), name="goal")], beta=2.0, iterations=25, seed=5
    )
    assert b.names == ("start", "goal")
    assert a.iterations == b.iterations
    assert np.allclose(a.promp.weight_mean, b.promp.weight_mean, rtol=1e-9, atol=1e-9)


def test_callables_get_whole_batches(angle):
    batches = []
    end = end_cost([0.0, 0.0])

    def cost(tr):
        batches.append(tr.copy())
        return end(tr)

    r = proguide.optimize(angle, [cost], beta=2.0, samples=37, iterations=6, seed=0, relevance_samples=23)
    # Per iteration: one batch of relevance samples and one of samples; from
    # the second iteration on, the relevance batch carries the previous
    # iteration's mean trajectory as one extra last row (its value is the
    # trace's value on the mean), and the last iteration's mean comes alone.
    assert r.iterations == 6
    shapes = [b.shape for b in batches]
    assert shapes == [(23, 100, 2), (37, 100, 2)] + [(24, 100, 2), (37, 100, 2)] * 5 + [(1, 100, 2)]
    means = [batches[2 * it][-1] for it in range(1, 6)] + [batches[-1][0]]
    assert np.array_equal(r.trace_mean[:, 0], end(np.array(means)))
    # The last mean is the result's mean trajectory (to the rounding of
    # another product).
    assert np.allclose(means[-1], r.promp.mean_trajectory(), rtol=0, atol=1e-12)
    # The sampled values are the batches' own rows (their mean, summed in
    # another order than NumPy's).
    for it in range(6):
        assert np.isclose(r.trace[it, 0], end(batches[2 * it + 1]).mean(), rtol=1e-14, atol=0)
    assert r.trace.shape == (r.iterations, 1)


def test_the_mean_rows_give_the_built_in_trace(angle):
    # The trace's values on the mean, taken from the extra rows, agree with
    # the built-in objective's (computed on the mean alone) to rounding.
    kw = dict(beta=2.0, iterations=12, seed=4)
    a = proguide.optimize(angle, [O.Start([-40.0, 0.0]), O.End([0.0, 0.0])], **kw)
    b = proguide.optimize(angle, [O.Start([-40.0, 0.0]), O.Custom(end_cost([0.0, 0.0]), name="end")], **kw)
    assert a.iterations == b.iterations == 12
    assert np.allclose(a.trace_mean, b.trace_mean, rtol=1e-9, atol=1e-12)


def test_a_batch_the_callable_keeps_is_never_overwritten(angle):
    # Batch arrays are reused between calls only when the callable kept no
    # reference (nor a view): kept ones keep their contents.
    kept = []

    def keeper(tr):
        kept.append((tr, tr.copy(), tr[:, -1, :]))
        return end_cost([0.0, 0.0])(tr)

    a = proguide.optimize(angle, [keeper], beta=2.0, iterations=8, seed=2)
    assert len(kept) == 2 * a.iterations + 1
    assert len({id(t) for t, _, _ in kept}) == len(kept)
    for tr, copy, view in kept:
        assert np.array_equal(tr, copy) and np.array_equal(view, copy[:, -1, :])
    # A kept view keeps its batch from being reused too.
    views = []

    def view_keeper(tr):
        v = tr[:, -1, :]
        views.append((v, v.copy()))
        return end_cost([0.0, 0.0])(tr)

    proguide.optimize(angle, [view_keeper], beta=2.0, iterations=8, seed=2)
    assert len(views) == 2 * 8 + 1
    for v, copy in views:
        assert np.array_equal(v, copy)
    # Reused or not, the same numbers.
    b = proguide.optimize(angle, [end_cost([0.0, 0.0])], beta=2.0, iterations=8, seed=2)
    assert np.array_equal(a.promp.weight_mean, b.promp.weight_mean)
    assert np.array_equal(a.trace, b.trace)


def test_a_callable_that_writes_into_its_batch_changes_nothing(angle):
    # The batch is a view of the binding's own buffer (each DoF's (S, steps)
    # block contiguous, no copy): a callable that overwrites it in place
    # gets the run of one that does not, bit for bit.
    goal = [0.0, 0.0]
    layouts = []

    def spoiler(tr):
        layouts.append((tr.shape[1:], tr.strides, tr[:, :, 0].flags.c_contiguous))
        c = end_cost(goal)(tr)
        tr -= 1e3
        tr[:, -1, :] = np.nan
        return c

    a = proguide.optimize(angle, [spoiler], beta=2.0, iterations=8, seed=2)
    b = proguide.optimize(angle, [end_cost(goal)], beta=2.0, iterations=8, seed=2)
    assert np.array_equal(a.promp.weight_mean, b.promp.weight_mean)
    assert np.array_equal(a.trace, b.trace) and np.array_equal(a.trace_mean, b.trace_mean)
    steps = angle.steps
    for shape, strides, block in layouts:
        assert shape == (steps, 2) and block
        assert strides[1] == 8 and strides[0] == 8 * steps


def test_the_gil_is_released(angle):
    # A long optimization with built-in objectives only runs without the GIL:
    # this thread keeps running Python while it is under way.
    done = threading.Event()
    result = {}

    def work():
        result["r"] = proguide.optimize(
            angle, [O.Via([-20.0, 20.0]), O.Jerk()], beta=1.0, iterations=400, samples=400, seed=0, epsilon=1e-12
        )
        done.set()

    t = threading.Thread(target=work)
    t.start()
    ticks = 0
    while not done.is_set():
        ticks += 1
    t.join()
    assert result["r"].iterations == 400
    assert ticks > 100_000


def test_a_raising_objective_is_named(angle):
    def broken(tr):
        raise KeyError("no such thing")

    with pytest.raises(proguide.ObjectiveError, match=r'objective "broken".*KeyError') as e:
        proguide.optimize(angle, [O.End([0.0, 0.0]), broken], iterations=5)
    assert isinstance(e.value.__cause__, KeyError)


def test_a_wrong_shape_is_named(angle):
    with pytest.raises(ValueError, match=r'objective "flat".*shape \(100, 1\).*expected \(100,\)'):
        proguide.optimize(angle, [O.Custom(lambda tr: np.zeros((len(tr), 1)), name="flat")], iterations=3)
    with pytest.raises(ValueError, match=r'objective "callable_0".*not an array of numbers'):
        proguide.optimize(angle, [lambda tr: "cheap"], iterations=3)


def test_a_nan_cost_is_named(angle):
    def nan_sometimes(tr):
        c = end_cost([0.0, 0.0])(tr)
        c[len(c) // 2] = np.nan
        return c

    with pytest.raises(ValueError, match=r'objective "nan_sometimes".*returned NaN for trajectory 50'):
        proguide.optimize(angle, [nan_sometimes], iterations=3)


def test_bad_settings_and_specs(angle):
    with pytest.raises(ValueError, match=r"objectives\[1\] \(end\)\.point: expected 2 coordinates, got 3"):
        proguide.optimize(angle, [O.Start([0.0, 0.0]), O.End([0.0, 0.0, 0.0])])
    with pytest.raises(ValueError, match=r"objectives\[0\]: unknown field `pont`"):
        proguide.optimize(angle, [{"kind": "end", "pont": [0, 0]}])
    with pytest.raises(ValueError, match=r'objectives\[0\]\.kind: unknown objective kind "teleport"'):
        proguide.optimize(angle, [{"kind": "teleport"}])
    with pytest.raises(ValueError, match="beta: must be a positive number"):
        proguide.optimize(angle, [O.End([0.0, 0.0])], beta=-1.0)
    with pytest.raises(ValueError, match="iterations: must be at least 1"):
        proguide.optimize(angle, [O.End([0.0, 0.0])], iterations=0)
    with pytest.raises(ValueError, match='algo: unknown optimizer "cma"'):
        proguide.optimize(angle, [O.End([0.0, 0.0])], algo="cma")
    with pytest.raises(TypeError, match="unexpected keyword argument 'sigma'"):
        proguide.optimize(angle, [O.End([0.0, 0.0])], sigma=1.0)
    with pytest.raises(ValueError, match='name "end" is used twice'):
        proguide.optimize(angle, [O.End([0.0, 0.0]), O.Custom(end_cost([0, 0]), name="end")])
    with pytest.raises(TypeError, match=r"objectives\[0\]: expected an objective"):
        proguide.optimize(angle, [42])
    one = proguide.ProMP.fit([read_csv_demos(LASA / "Angle.csv")[1][0]], n_basis=5, steps=20)
    with pytest.raises(ValueError, match=r"zero variance.*init_var="):
        proguide.optimize(one, [O.End([0.0, 0.0])])
    r = proguide.optimize(one, [O.End([0.0, 0.0])], init_var=1.0, beta=1.0, iterations=50, seed=1)
    assert np.linalg.norm(r.promp.mean_trajectory()[-1]) < np.linalg.norm(one.mean_trajectory()[-1])


def test_the_result_prints_a_summary_not_its_traces(angle):
    r = proguide.optimize(angle, [O.Start([-40.0, 0.0]), O.End([0.0, 0.0])], beta=2.0, iterations=30, seed=1)
    text = repr(r)
    # One line whatever the number of iterations, with the last values on the mean.
    assert "\n" not in text and len(text) < 300
    assert f"iterations={r.iterations}" in text
    end = float(np.linalg.norm(r.promp.mean_trajectory()[-1] - [0.0, 0.0]))
    assert r.trace_mean[-1][1] == pytest.approx(end, rel=1e-9, abs=1e-12)
    assert f"end={r.trace_mean[-1][1]:.6g}" in text


@pytest.mark.parametrize("algo", ["pro", "rwr"])
def test_full_covariance_equals_the_command_line(tmp_path, angle, algo):
    f = tmp_path / "p.json"
    angle.save(f)
    (tmp_path / "task.toml").write_text(TASK)
    out = tmp_path / "r.json"
    run_cli(
        "optimize", f, "--task", tmp_path / "task.toml", "--algo", algo, "--cov", "full", "--seed", "3",
        "-o", out, "--quiet",
    )
    cli = read_json(out)
    objs = [O.Start([-40.0, 0.0]), O.Via([-20.0, 20.0]).plus(0.01, O.Length()), O.End([0.0, 0.0])]
    r = proguide.optimize(angle, objs, algo=algo, beta=2.0, iterations=40, seed=3, full_covariance=True)
    assert r.iterations == cli["iterations"]
    p = r.promp
    assert not p.is_diagonal
    assert p.weight_mean.tolist() == cli["promp"]["mean"]
    assert p.weight_cov.tolist() == cli["promp"]["cov"]
    trace = np.array([[row["objectives"][n] for n in r.names] for row in cli["trace"]])
    assert np.array_equal(r.trace, trace)
    # A full covariance, positive semi-definite (7 demonstrations give the
    # fitted covariance rank 6 of 20: the directions no sample explores
    # keep their zero variance), and not the diagonal run's.
    ev = np.linalg.eigvalsh(p.weight_cov)
    assert ev.min() >= -1e-10 * ev.max() and ev.max() > 0
    d = proguide.optimize(angle, objs, algo=algo, beta=2.0, iterations=40, seed=3)
    assert np.abs(p.weight_cov - np.diag(np.diag(p.weight_cov))).max() > 1e-6 * np.abs(p.weight_cov).max()
    assert not np.allclose(p.weight_mean, d.promp.weight_mean)


def test_full_covariance_pro_with_a_python_objective(angle):
    kw = dict(beta=5.0, iterations=30, seed=11, full_covariance=True)
    goal = [-5.0, 10.0]
    a = proguide.optimize(angle, [O.End(goal)], **kw)
    b = proguide.optimize(angle, [end_cost(goal)], **kw)
    assert a.iterations == b.iterations
    scale = np.abs(a.promp.weight_mean).max()
    assert np.abs(a.promp.weight_mean - b.promp.weight_mean).max() <= 1e-9 * scale
    assert np.allclose(a.promp.weight_cov, b.promp.weight_cov, rtol=1e-7, atol=1e-12 * np.abs(a.promp.weight_cov).max())
    before = np.linalg.norm(angle.mean_trajectory()[-1] - goal)
    assert np.linalg.norm(b.promp.mean_trajectory()[-1] - goal) < 0.5 * before
    with pytest.raises(ValueError, match="full_covariance: RWPO learns a diagonal covariance only"):
        proguide.optimize(angle, [end_cost(goal)], algo="rwpo", iterations=2, full_covariance=True)
