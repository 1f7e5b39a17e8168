"""Guide: the same dict as `proguide guide eval`, and the force law's shape."""

import json

import numpy as np
import pytest

import proguide
from conftest import LASA, read_csv_demos, run_cli


@pytest.fixture(scope="module")
def promp_file(tmp_path_factory):
    d = tmp_path_factory.mktemp("guide")
    f = d / "angle.json"
    run_cli("fit", "--demos", LASA / "Angle.csv", "--basis", "10", "-o", f, "--quiet")
    return f


@pytest.mark.parametrize(
    "pos, extra, gains",
    [
        ([-20.0, 20.0], {}, {}),
        ([-30.0, 5.0], {"vel": [1.0, -2.0]}, {"k_ref": 300.0, "f_max": 50.0}),
        ([-10.0, 25.0], {"prev_phase": 0.4}, {"window": 0.05, "damping": 2.0}),
    ],
)
def test_eval_equals_the_command_line(promp_file, pos, extra, gains):
    args = ["guide", "eval", promp_file, f"--pos={pos[0]},{pos[1]}"]
    if "vel" in extra:
        args.append(f"--vel={extra['vel'][0]},{extra['vel'][1]}")
    if "prev_phase" in extra:
        args += ["--prev-phase", str(extra["prev_phase"])]
    for k, v in gains.items():
        args += [f"--{k.replace('_', '-')}", str(v)]
    cli = json.loads(run_cli(*args).stdout)
    g = proguide.Guide(proguide.ProMP.load(promp_file), **gains)
    assert g.positions == 2 and not g.has_orientation
    out = g.eval(pos, **extra)
    assert out == cli


def test_force_points_back_to_the_mean():
    _, demos, _ = read_csv_demos(LASA / "Line.csv")
    p = proguide.ProMP.fit(demos, n_basis=8, steps=100)
    g = proguide.Guide(p, f_max=1e6)
    m = p.mean_trajectory()[50]
    on = g.eval(m)
    assert on["distance"] < 1e-6 and np.linalg.norm(on["force"]) < 1e-3
    t = np.array(on["tangent"])
    normal = np.array([-t[1], t[0]])
    off = g.eval(m + 0.5 * normal)
    f = np.array(off["force"])
    # Towards the mean, across the tangent, with the stiffness across it.
    assert f @ normal < 0 and abs(f @ t) < 1e-6 * np.linalg.norm(f)
    assert np.isclose(np.linalg.norm(f), off["min_stiffness"] * off["distance"], rtol=1e-6)


def test_settings_and_errors(promp_file):
    p = proguide.ProMP.load(promp_file)
    assert proguide.Guide(p, k_ref=123.0).settings["k_ref"] == 123.0
    with pytest.raises(TypeError, match='unexpected setting "stiffness"'):
        proguide.Guide(p, stiffness=1.0)
    with pytest.raises(ValueError, match="k_min"):
        proguide.Guide(p, k_min=-1.0)
    g = proguide.Guide(p)
    with pytest.raises(ValueError, match="pos: expected 2 values, got 3"):
        g.eval([0.0, 0.0, 0.0])
    with pytest.raises(ValueError, match=r"prev_phase: must be a phase in \[0, 1\]"):
        g.eval([0.0, 0.0], prev_phase=1.5)
    with pytest.warns(UserWarning, match="quat ignored: a 2-D guide has no orientation"):
        g.eval([0.0, 0.0], quat=[1.0, 0.0, 0.0, 0.0])
    five = proguide.ProMP.fit([np.random.default_rng(0).normal(size=(20, 5))] * 2, n_basis=4, steps=20)
    with pytest.raises(ValueError, match="a guide needs a 2-D, 3-D or 6-D pose ProMP"):
        proguide.Guide(five)
