"""Errors are Python exceptions naming what is wrong; no Rust panic reaches
Python."""

import numpy as np
import pytest

import proguide
from conftest import LASA, read_csv_demos


@pytest.fixture(scope="module")
def p():
    _, demos, _ = read_csv_demos(LASA / "Angle.csv")
    return proguide.ProMP.fit(demos, n_basis=6, steps=30)


def test_a_panic_becomes_a_runtime_error():
    # PyO3 would raise its PanicException, a BaseException that `except
    # Exception` does not catch; the guard turns it into a RuntimeError.
    with pytest.raises(RuntimeError, match="internal error in proguide.*deliberate panic"):
        proguide._native._panic_for_test()
    try:
        proguide._native._panic_for_test()
    except Exception as e:  # noqa: BLE001 - the point of the test
        assert type(e) is RuntimeError


def test_fit_errors():
    good = [np.zeros((10, 2)), np.ones((12, 2))]
    with pytest.raises(ValueError, match="n_basis: need at least 2 basis functions, got 1"):
        proguide.ProMP.fit(good, n_basis=1)
    with pytest.raises(ValueError, match="steps: need at least 2 time steps"):
        proguide.ProMP.fit(good, steps=1)
    with pytest.raises(ValueError, match="ridge"):
        proguide.ProMP.fit(good, ridge=-1.0)
    with pytest.raises(ValueError, match="width"):
        proguide.ProMP.fit(good, width=0.0)
    with pytest.raises(ValueError, match="demo 1: has 3 DoFs, the first has 2"):
        proguide.ProMP.fit([np.zeros((10, 2)), np.zeros((10, 3))])
    with pytest.raises(ValueError, match="demo 0: demo: value NaN at index 3 is not finite"):
        proguide.ProMP.fit([np.array([[0.0, 1.0], [2.0, np.nan]]), np.zeros((4, 2))])
    with pytest.raises(ValueError, match="demo 1: needs at least 2 samples, has 1"):
        proguide.ProMP.fit([np.zeros((3, 2)), np.zeros((1, 2))])
    with pytest.raises(ValueError, match="no demonstrations"):
        proguide.ProMP.fit([])
    with pytest.raises(ValueError, match=r"trajectories\[0\]: expected a 2-D array"):
        proguide.ProMP.fit([np.zeros((2, 2, 2))])
    with pytest.raises(ValueError, match=r"trajectories\[1\]: expected an array of numbers"):
        proguide.ProMP.fit([np.zeros((3, 2)), [[1, 2], [3]]])
    with pytest.raises(ValueError, match='unknown phase rule "clock"'):
        proguide.ProMP.fit(good, phase="clock")
    with pytest.raises(ValueError, match='phase: the phase rule "time" needs time stamps'):
        proguide.ProMP.fit(good, phase="time")
    with pytest.raises(ValueError, match=r"demo 1: times\[3\]: time 2 does not increase"):
        proguide.ProMP.fit(good, times=[np.arange(10.0), np.array([0, 1, 2, 2, 3, 4, 5, 6, 7, 8, 9, 10.0])], phase="time")
    with pytest.raises(ValueError, match="dof_names: has 1 names for 2 DoFs"):
        proguide.ProMP.fit(good, dof_names=["x"])
    with pytest.raises(TypeError, match="n_basis: expected an integer"):
        proguide.ProMP.fit(good, n_basis=2.5)


def test_distribution_errors(p):
    w = p.n_weights
    with pytest.raises(ValueError, match="mean: has 7 weights, which is not a positive multiple of n_basis = 6"):
        proguide.ProMP.from_weight_distribution(np.zeros(7), np.eye(7), n_basis=6)
    with pytest.raises(ValueError, match=r"cov: expected a 12 x 12 matrix, got 11 x 11"):
        proguide.ProMP.from_weight_distribution(np.zeros(w), np.eye(w - 1), n_basis=6)
    asym = np.eye(w)
    asym[0, 1] = 0.5
    with pytest.raises(ValueError, match=r"cov\[0\]\[1\]: the matrix is not symmetric"):
        proguide.ProMP.from_weight_distribution(np.zeros(w), asym, n_basis=6)
    neg = np.eye(w)
    neg[2, 2] = -1.0
    with pytest.raises(ValueError, match="cov"):
        proguide.ProMP.from_weight_distribution(np.zeros(w), neg, n_basis=6)
    with pytest.raises(ValueError, match=r"var: variance 1 is negative \(-1\)"):
        proguide.ProMP.from_weight_distribution(np.zeros(w), -np.arange(w, dtype=float), n_basis=6)
    with pytest.raises(ValueError, match="mean: value inf at index 0 is not finite"):
        proguide.ProMP.from_weight_distribution(np.r_[np.inf, np.zeros(w - 1)], np.eye(w), n_basis=6)


def test_trajectory_and_conditioning_errors(p):
    with pytest.raises(ValueError, match=r"t: must be in \[0, 1\], got 1.5"):
        p.condition_position([0.0, 0.0], 1.5)
    with pytest.raises(ValueError, match="y: expected 2 coordinates"):
        p.condition_position([0.0, 0.0, 0.0], 0.5)
    with pytest.raises(ValueError, match="y: value NaN"):
        p.condition_position([np.nan, 0.0], 0.5)
    with pytest.raises(ValueError, match=r"y_cov: expected a 2 x 2 matrix, got 3 x 3"):
        p.condition_position([0.0, 0.0], 0.5, y_cov=np.eye(3))
    with pytest.raises(ValueError, match="y_cov: .*not positive definite"):
        p.condition_position([0.0, 0.0], 0.5, y_cov=-1e6 * np.eye(2))
    with pytest.raises(ValueError, match=r"weights: expected 12 weights \(DoF-major\), got 3"):
        p.trajectory([1.0, 2.0, 3.0])
    with pytest.raises(ValueError, match="n: must be at least 1"):
        p.sample_trajectories(0)
    with pytest.raises(ValueError, match="n: .*MAX_SAMPLES"):
        p.sample_trajectories(10**9)
    with pytest.raises(ValueError, match='order: expected "dof" or "time"'):
        p.cov_trajectory(order="row")
    with pytest.raises(TypeError, match="ProMP.fit"):
        proguide.ProMP(None)


def test_file_errors(tmp_path, p):
    with pytest.raises(FileNotFoundError, match="missing.json"):
        proguide.ProMP.load(tmp_path / "missing.json")
    with pytest.raises(FileNotFoundError, match="nope.csv"):
        proguide.read_demos(tmp_path / "nope.csv")
    with pytest.raises(OSError, match="no_dir"):
        p.save(tmp_path / "no_dir" / "p.json")
    bad = tmp_path / "bad.json"
    bad.write_text('{"format": "proguide.promp.v1", "dofs": 2}')
    with pytest.raises(ValueError, match=r'bad.json: field "basis": missing'):
        proguide.ProMP.load(bad)
    bad.write_text("{not json")
    with pytest.raises(ValueError, match="bad.json"):
        proguide.ProMP.load(bad)
    csv = tmp_path / "d.csv"
    csv.write_text("demo,t,x\n0,0,1\n0,1,oops\n")
    with pytest.raises(ValueError, match="d.csv: line 3"):
        proguide.read_demos(csv)
    with pytest.raises(ValueError, match="unknown demonstration format"):
        proguide.read_demos(tmp_path / "d.txt")
    with pytest.raises(TypeError, match="file: expected a path"):
        proguide.ProMP.load(42)
