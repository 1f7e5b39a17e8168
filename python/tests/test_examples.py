"""Every example in examples/python runs (with --fast: short loops)."""

import importlib.util
import os
import subprocess
import sys

import pytest

from conftest import REPO

EXAMPLES = sorted((REPO / "examples" / "python").glob("*.py"))

# What each example must print (its claim, checked by the example's own
# assertions too).
EXPECT = {
    "fit_lasa.py": "wrote ",
    "condition.py": "samples pass within",
    "optimize_python_objective.py": "after: the mean goes 0.000 into the disc",
    "train_and_query.py": "held-out success without optimization",
    "arm_plan.py": "within the limits: True",
    "ray_train.py": "equal to the local run: True",
}

# The Ray example needs ray: skipped where it cannot be imported, unless
# PROGUIDE_REQUIRE_RAY is set (tools/test installs ray and sets it, so that
# CI really runs it).
HAVE_RAY = importlib.util.find_spec("ray") is not None


def test_every_example_is_listed():
    assert {p.name for p in EXAMPLES} == set(EXPECT)


@pytest.mark.parametrize("example", EXAMPLES, ids=lambda p: p.name)
def test_example_runs(example, tmp_path):
    if example.name == "ray_train.py" and not HAVE_RAY and not os.environ.get("PROGUIDE_REQUIRE_RAY"):
        pytest.skip("ray is not installed (pip install ray; PROGUIDE_REQUIRE_RAY=1 makes this a failure)")
    args = [sys.executable, str(example), "--fast"]
    if "--out" in example.read_text():
        out = tmp_path / ("out.json" if example.name == "optimize_python_objective.py" else "out")
        args += ["--out", str(out)]
    r = subprocess.run(args, capture_output=True, text=True, cwd=tmp_path)
    assert r.returncode == 0, f"{example.name} failed:\n{r.stdout}\n{r.stderr}"
    assert EXPECT[example.name] in r.stdout, r.stdout
