"""Modes and the batched loop: a 2-D reach past a post (a task file with a
clearance objective), trained from demonstrations that pass it on both
sides. The Python package's models, queries and alternatives equal the
command line's; the batched loop gives the same result whatever runs its
jobs (in this process, processes, threads)."""

import json
from concurrent.futures import ProcessPoolExecutor, ThreadPoolExecutor

import numpy as np
import pytest

import proguide
from conftest import REPO, read_json, run_cli

TASK = REPO / "examples" / "tasks" / "reach_past_post.toml"
ITER = 8


def reach_demos(n_env=10, points=50):
    """Paths (0, 0) -> (4, yg) bent round the post at (2, yo): above it
    (y = yo + 1 or 1.2 at x = 2) in the even environments, below it in the
    odd ones; two demonstrations per environment."""
    rng = np.random.default_rng(5)
    s = np.linspace(0.0, 1.0, points)
    envs = []
    for i in range(n_env):
        yo, yg = rng.uniform(-0.3, 0.3), rng.uniform(-0.5, 0.5)
        side = 1.0 if i % 2 == 0 else -1.0
        ds = []
        for off in (1.0, 1.2):
            b = yo + side * off - yg / 2.0
            ds.append(np.stack([4.0 * s, yg * s + b * np.sin(np.pi * s)], axis=1).tolist())
        envs.append({"env": [yo, yg], "demos": ds})
    return {"dof_names": ["x", "y"], "environments": envs}


def left_of_post(traj, env):
    """The side rule: with d the start-to-end direction and c the closest
    point to the post p, left when d x (c - p) >= 0."""
    p = np.array([2.0, env[0]])
    d = traj[-1] - traj[0]
    c = traj[np.argmin(((traj - p) ** 2).sum(axis=1))]
    return d[0] * (c[1] - p[1]) - d[1] * (c[0] - p[0]) >= 0.0


def untimed(summary):
    return {k: v for k, v in summary.items() if k not in ("seconds", "timing")}


@pytest.fixture(scope="module")
def demos_file(tmp_path_factory):
    f = tmp_path_factory.mktemp("reach") / "demos.json"
    f.write_text(json.dumps(reach_demos()))
    return f


@pytest.fixture(scope="module")
def reach_cli(tmp_path_factory, demos_file):
    out = {}
    for modes in ("all", "1"):
        d = tmp_path_factory.mktemp(f"reach-{modes}") / "out"
        run_cli(
            "train", "--task-file", TASK, "--demos", demos_file, "--iterations", ITER, "--seed", 1,
            "--modes", modes, "--out-dir", d, "--quiet",
        )
        out[modes] = d
    return out


@pytest.fixture(scope="module")
def reach_py(demos_file):
    return proguide.train(TASK, demos=demos_file, iterations=ITER, seed=1)


def test_modal_model_equals_the_command_line(reach_cli, reach_py):
    m = reach_py
    assert m.to_json() == (reach_cli["all"] / "model.json").read_text()
    doc = json.loads(m.to_json())
    assert doc["format"] == "proguide.mapping.v2" and doc["obstacles"] == ["post"]
    assert m.obstacles == ["post"]
    assert m.modes == ["post:right", "post:left"]
    # Five environments of the demonstrations pass above the post, five below.
    assert len(m.baseline) == 10
    sizes = {x["name"]: len(x["envs"]) for x in json.loads(m.baseline.to_json())["modes"]}
    assert sizes == {"post:left": 5, "post:right": 5}
    cli = read_json(reach_cli["all"] / "summary.json")
    for key in ("solved", "unsolved", "gpr_pro", "gpr_only", "dataset_size"):
        assert m.summary[key] == cli[key], key


def test_alternatives_rank_both_sides(reach_cli, reach_py):
    loaded = proguide.Mapping.load(reach_cli["all"] / "model.json")
    for env in ([0.1, 0.3], [-0.2, -0.4], [0.0, 0.0]):
        alts = loaded.alternatives(env)
        assert [a.name for a in alts] != [] and {a.name for a in alts} == {"post:left", "post:right"}
        assert {a.mode for a in alts} == {0, 1}
        # Each mode's mean passes the post on its own side.
        for a in alts:
            assert left_of_post(a.promp.mean_trajectory(), env) == (a.name == "post:left"), (env, a.name)
        # Ranked: solved first, then the lower cost.
        key = [(not a.solved, a.cost) for a in alts]
        assert key == sorted(key)
        best = alts[0].promp
        assert best.to_json() == loaded.query(env).to_json()
        assert alts[0].solved
        traj = best.mean_trajectory()
        dist = np.hypot(traj[:, 0] - 2.0, traj[:, 1] - env[0]).min()
        assert dist >= 0.5


def test_query_equals_the_command_line(tmp_path, reach_cli):
    for modes in ("all", "1"):
        model = reach_cli[modes] / "model.json"
        out = tmp_path / f"q-{modes}.json"
        run_cli("query", model, "--env=0.1,-0.2", "-o", out)
        got = json.loads(proguide.Mapping.load(model).query([0.1, -0.2]).to_json())
        assert got == read_json(out)


def test_single_gp_reads_v1(reach_cli, demos_file):
    m = proguide.train(TASK, demos=demos_file, iterations=ITER, seed=1, modes=1)
    assert m.to_json() == (reach_cli["1"] / "model.json").read_text()
    assert json.loads(m.to_json())["format"] == "proguide.mapping.v1"
    loaded = proguide.Mapping.load(reach_cli["1"] / "model.json")
    assert loaded.modes == ["single"] and loaded.obstacles == []
    (a,) = loaded.alternatives([0.0, 0.0])
    assert (a.name, a.mode, a.solved) == ("single", 0, False) and np.isnan(a.cost)
    # One GP averages the detours above and below the post: its mean at
    # yo = yg = 0 runs close to the post, unlike either mode's.
    tr = a.promp.mean_trajectory()
    assert np.hypot(tr[:, 0] - 2.0, tr[:, 1]).min() < 0.5
    with pytest.raises(ValueError, match='modes: expected "all"'):
        proguide.train(TASK, demos=demos_file, iterations=2, modes=2)


def test_batched_loop_is_the_same_on_every_executor(demos_file):
    kw = dict(demos=demos_file, iterations=9, seed=2, batch=3, held_out=20)
    local = proguide.train(TASK, **kw)
    with ProcessPoolExecutor(2) as ex:
        procs = proguide.train(TASK, executor=ex, **kw)
    with ThreadPoolExecutor(3) as ex:
        threads = proguide.train(TASK, executor=ex, **kw)
    for other in (procs, threads):
        assert other.to_json() == local.to_json()
        assert other.baseline.to_json() == local.baseline.to_json()
        assert untimed(other.summary) == untimed(local.summary)
    # A batch of three is inferred from one state: not the sequential loop.
    seq = proguide.train(TASK, **dict(kw, batch=1))
    assert seq.to_json() != local.to_json()


def test_batch_one_on_an_executor_is_the_command_line(tmp_path):
    # The particle loop with B = 1 on threads: bit-identical to `proguide train`.
    run_cli("train", "--task", "particle", "--iterations", 10, "--seed", 4, "--out-dir", tmp_path / "cli", "--quiet")
    with ThreadPoolExecutor(2) as ex:
        m = proguide.train("particle", iterations=10, seed=4, executor=ex)
    assert m.to_json() == (tmp_path / "cli" / "model.json").read_text()
    cli = read_json(tmp_path / "cli" / "summary.json")
    assert untimed(m.summary) == untimed(cli)


def test_batch_on_the_command_line(tmp_path, demos_file):
    run_cli(
        "train", "--task-file", TASK, "--demos", demos_file, "--iterations", 9, "--seed", 2,
        "--batch", 3, "--out-dir", tmp_path / "b3", "--quiet",
    )
    m = proguide.train(TASK, demos=demos_file, iterations=9, seed=2, batch=3)
    assert m.to_json() == (tmp_path / "b3" / "model.json").read_text()


def test_trainer_steps_and_errors(demos_file):
    tr = proguide.Trainer(TASK, demos=demos_file, iterations=5, seed=2, held_out=10)
    spec = json.loads(tr.task_spec)
    assert spec["task"] == "file" and spec["text"] == TASK.read_text()
    assert json.loads(tr.optim)["samples"] == 60
    jobs = tr.take_jobs(2)
    assert [json.loads(j)["index"] for j in jobs] == [0, 1]
    with pytest.raises(ValueError, match="commit the outcomes"):
        tr.take_jobs(1)
    outs = [proguide.run_job(tr.task_spec, j, tr.optim) for j in jobs]
    # The in-process runner gives the same outcomes; the task's own PRO
    # settings are those of the loop.
    assert tr.run_jobs(jobs) == outs
    assert [proguide.run_job(tr.task_spec, j) for j in jobs] == outs
    with pytest.raises(ValueError, match="1 outcomes for 2 jobs"):
        tr.commit(outs[:1])
    tr.commit(outs[::-1])  # any order
    with pytest.raises(ValueError, match="not handed out"):
        tr.finish()
    while tr.remaining:
        tr.commit(tr.run_jobs(tr.take_jobs(2)))
    m = tr.finish()
    assert m.summary["iterations"] == 5
    with pytest.raises(ValueError, match="finish was already called"):
        tr.finish()
    with pytest.raises(ValueError, match="task_spec"):
        proguide.run_job('{"task": "plane"}', jobs[0])
    with pytest.raises(ValueError, match="job"):
        proguide.run_job(spec_text(tr), "{}")
    with pytest.raises(ValueError, match="the arm's refinement loop runs in-process only"):
        proguide.Trainer("arm")
    with pytest.raises(TypeError, match="executor"):
        proguide.train(TASK, demos=demos_file, iterations=2, executor=object())


def test_working_ahead_on_the_next_inferences_changes_no_result(demos_file):
    # Trainer.advance between take_jobs and commit (what train(executor=...)
    # does while the executor runs a batch) only moves work earlier.
    def run(ahead):
        tr = proguide.Trainer(TASK, demos=demos_file, iterations=7, seed=3, batch=2, held_out=10)
        while tr.remaining:
            jobs = tr.take_jobs(2)
            for _ in range(ahead):
                tr.advance()
            tr.commit(tr.run_jobs(jobs))
        return tr.finish()

    plain, ahead = run(0), run(3)
    assert ahead.to_json() == plain.to_json()
    assert untimed(ahead.summary) == untimed(plain.summary)
    done = proguide.Trainer(TASK, demos=demos_file, iterations=1, seed=3, held_out=10)
    done.commit(done.run_jobs(done.take_jobs(1)))
    done.finish()
    with pytest.raises(ValueError, match="the loop's result was taken"):
        done.advance()


def spec_text(tr):
    return tr.task_spec


def test_the_mapped_guide_follows_the_side_the_device_is_on(reach_cli):
    env = [0.0, 0.1]
    m = proguide.Mapping.load(reach_cli["all"] / "model.json")
    alts = m.alternatives(env)
    best, other = alts[0], alts[1]
    for follow, switches in ((best, 0), (other, 1)):
        # A position recorded at every call (a slow loop; the defaults suit 1 kHz).
        g = m.guide(env, select={"every": 1, "window": 15})
        assert sorted(g.modes) == ["post:left", "post:right"] and g.mode == best.name
        # The device moves along the first 40 % of this mode's mean.
        path = follow.promp.mean_trajectory()
        for x in path[: int(0.4 * len(path))]:
            out = g.eval(x)
            assert np.all(np.isfinite(out["force"]))
        assert (g.mode, g.switches) == (follow.name, switches), repr(g)
        # Pushed 0.3 off that mean away from the post, the force pulls the
        # device back towards this side's path, not across the post.
        k = int(0.4 * len(path))
        c = path[k]
        away = c - np.array([2.0, env[0]])
        away /= np.linalg.norm(away)
        f = np.array(g.eval(c + 0.3 * away)["force"])
        assert f @ away < 0.0, (follow.name, f)
        # The goal moves: the device's side is kept.
        g.set_env([0.0, -0.1])
        assert g.mode == follow.name
    with pytest.raises(ValueError, match="env"):
        g.set_env([0.0])
    with pytest.raises(ValueError, match="pos"):
        g.eval([np.nan, 0.0])
    with pytest.raises(ValueError, match="env"):
        m.guide([1.0, 2.0, 3.0])
    with pytest.raises(TypeError, match="k_reff"):
        m.guide(env, k_reff=1.0)
    with pytest.raises(TypeError, match='unexpected select setting "evry"'):
        m.guide(env, select={"evry": 1})
    with pytest.raises(ValueError, match="select.every"):
        m.guide(env, select={"every": 0})
    # With the 1 kHz defaults, 20 calls record two positions: too few to switch.
    g = m.guide(env)
    for x in other.promp.mean_trajectory()[:20]:
        g.eval(x)
    assert (g.mode, g.switches) == (best.name, 0)


def test_the_mapped_guide_of_one_gp_is_the_guide_of_its_query(reach_cli):
    env = [0.1, -0.2]
    m = proguide.Mapping.load(reach_cli["1"] / "model.json")
    g = m.guide(env, k_ref=300.0)
    plain = proguide.Guide(m.query(env), k_ref=300.0)
    assert g.modes == ["single"] == [g.mode]
    assert g.settings == plain.settings and g.settings["k_ref"] == 300.0
    prev = None
    for x in m.query(env).mean_trajectory()[::5] + 0.05:
        a = g.eval(x, prev_phase=prev)
        b = plain.eval(x, prev_phase=prev)
        assert a.pop("mode") == "single"
        assert a == b
        prev = b["phase"]
