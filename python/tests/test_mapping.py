"""train and Mapping: the same runs and model files as `proguide train`,
queries equal to `proguide query`."""

import json

import numpy as np
import pytest

import proguide
from conftest import REPO, read_json, run_cli

ITER = 12


@pytest.fixture(scope="module")
def particle_cli(tmp_path_factory):
    d = tmp_path_factory.mktemp("particle")
    run_cli("train", "--task", "particle", "--iterations", ITER, "--seed", "4", "--out-dir", d / "out", "--quiet")
    return d / "out"


@pytest.fixture(scope="module")
def particle_py():
    return proguide.train("particle", iterations=ITER, seed=4)


def test_particle_model_equals_the_command_line(tmp_path, particle_cli, particle_py):
    m = particle_py
    f = tmp_path / "model.json"
    m.save(f)
    assert f.read_text() == (particle_cli / "model.json").read_text()
    assert m.baseline.to_json() == (particle_cli / "model_gpr_only.json").read_text()
    cli = read_json(particle_cli / "summary.json")
    for key in ("solved", "unsolved", "gpr_pro", "gpr_only", "dataset_size", "iterations"):
        assert m.summary[key] == cli[key], key
    assert (m.task, m.env_dim, m.env_names) == ("particle", 4, ["xc", "yc", "xg", "yg"])
    assert m.env_ranges[0] == (2.0, 8.0)


def test_query_equals_the_command_line(tmp_path, particle_cli, particle_py):
    env = [5.0, 5.0, 8.0, 5.0]
    out = tmp_path / "q.json"
    run_cli("query", particle_cli / "model.json", "--env=5,5,8,5", "-o", out)
    want = read_json(out)
    loaded = proguide.Mapping.load(particle_cli / "model.json")
    assert json.loads(loaded.query(env).to_json()) == want
    # The trained mapping's GP was grown by incremental updates, the loaded
    # one is factored afresh from the same data: equal to rounding (about
    # 1e-9 relative after 40 updates).
    fresh = particle_py.query(env)
    assert np.allclose(fresh.weight_mean, want["mean"], rtol=1e-7, atol=1e-9)
    assert np.allclose(fresh.weight_var, want["var"], rtol=1e-7, atol=1e-12)
    assert loaded.summary is None and loaded.baseline is None and len(loaded) == len(particle_py)
    p = loaded.query(env)
    assert p.is_diagonal and (p.n_dims, p.steps) == (2, 200)


def test_options_and_user_datasets(tmp_path, particle_cli):
    # The simulated run's demonstrations as the user's dataset, through a
    # task file (the built-in task declared in examples/tasks/particle.toml).
    demos = particle_cli / "demonstrations.json"
    task = REPO / "examples" / "tasks" / "particle.toml"
    run_cli(
        "train", "--task-file", task, "--demos", demos, "--iterations", 6, "--seed", "2",
        "--out-dir", tmp_path / "cli", "--quiet",
    )
    m = proguide.train(task, demos=demos, iterations=6, seed=2)
    assert m.to_json() == (tmp_path / "cli" / "model.json").read_text()
    assert m.task == "particle"
    # The same dataset given as Python data: the same model.
    doc = read_json(demos)
    pairs = [(e["env"], [np.array(d) for d in e["demos"]]) for e in doc["environments"]]
    m2 = proguide.train(str(task), demos=pairs, iterations=6, seed=2)
    assert m2.to_json() == m.to_json()
    assert proguide.train(str(task), demos=doc, iterations=6, seed=2).to_json() == m.to_json()
    # Options are fields of the task's settings.
    s = proguide.train("particle", iterations=3, seed=1, steps=60, basis=6, held_out=10)
    assert (s.steps, s.n_basis) == (60, 6) and s.summary["held_out"] == 10


def test_alpha_and_cov_equal_the_command_line(tmp_path):
    # The kernel chosen from the data and the full-covariance PRO, as
    # `--alpha auto --cov full`; a fixed alpha overriding a task file's.
    run_cli(
        "train", "--task", "particle", "--iterations", ITER, "--seed", "4", "--alpha", "auto",
        "--cov", "full", "--out-dir", tmp_path / "auto", "--quiet",
    )
    m = proguide.train("particle", iterations=ITER, seed=4, alpha="auto", cov="full")
    assert m.to_json() == (tmp_path / "auto" / "model.json").read_text()
    cli = read_json(tmp_path / "auto" / "summary.json")
    assert m.summary["alpha_chosen"] == cli["alpha_chosen"] and cli["alpha_history"]
    untimed = lambda h: [{k: v for k, v in r.items() if k != "seconds"} for r in h]  # noqa: E731
    assert untimed(m.summary["alpha_history"]) == untimed(cli["alpha_history"])
    assert m.summary["gpr_pro"] == cli["gpr_pro"]
    # Not the default kernel's model.
    assert m.to_json() != proguide.train("particle", iterations=ITER, seed=4, cov="full").to_json()
    demos = tmp_path / "auto" / "demonstrations.json"
    task = REPO / "examples" / "tasks" / "particle.toml"
    run_cli(
        "train", "--task-file", task, "--demos", demos, "--iterations", 6, "--seed", "2",
        "--alpha", "0.01", "--out-dir", tmp_path / "fixed", "--quiet",
    )
    f = proguide.train(task, demos=demos, iterations=6, seed=2, alpha=0.01)
    assert f.to_json() == (tmp_path / "fixed" / "model.json").read_text()
    assert json.loads(f.to_json())["alpha"] == 0.01
    for bad in ("sometimes", -1.0, 0, [1.0]):
        with pytest.raises(ValueError, match="alpha"):
            proguide.train("particle", iterations=2, alpha=bad)


def test_train_errors(tmp_path):
    with pytest.raises(TypeError, match=r"unexpected option bases; options: .*basis"):
        proguide.train("particle", iterations=2, bases=3)
    with pytest.raises(ValueError, match="task: unknown task 'plane'"):
        proguide.train("plane")
    with pytest.raises(ValueError, match="steps"):
        proguide.train("particle", iterations=2, steps=1)
    with pytest.raises(FileNotFoundError, match="missing.json"):
        proguide.train("particle", demos=tmp_path / "missing.json", iterations=2)
    with pytest.raises(ValueError, match="a task file needs demonstrations"):
        proguide.train(REPO / "examples" / "tasks" / "particle.toml", iterations=2)
    bad = tmp_path / "bad.json"
    bad.write_text('{"environments": [{"env": [1, 2], "demos": [[[0, 0], [1, 1]]]}]}')
    with pytest.raises(ValueError, match="bad.json"):
        proguide.train("particle", demos=bad, iterations=2)
    small = proguide.train("particle", iterations=1, held_out=1)
    with pytest.raises(ValueError, match=r"env: the mapping \(particle: xc, yc, xg, yg\) expects 4 values, got 2"):
        small.query([1.0, 2.0])
    with pytest.raises(FileNotFoundError):
        proguide.Mapping.load(tmp_path / "none.json")
    (tmp_path / "p.json").write_text('{"format": "proguide.promp.v1"}')
    with pytest.raises(ValueError, match=r'p.json: field "format": expected "proguide.mapping.v1"'):
        proguide.Mapping.load(tmp_path / "p.json")
