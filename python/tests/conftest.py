"""Shared helpers: the repository's data and the `proguide` command line.

The tests compare the Python package with the command line built from the
same workspace: set PROGUIDE_BIN to the binary, or build it first
(`cargo build -p proguide-cli`; tools/test does, through `cargo test`).
"""

from __future__ import annotations

import json
import os
import subprocess
from pathlib import Path
from typing import Any, List

import pytest

REPO = Path(__file__).resolve().parents[2]
DATA = REPO / "data"
LASA = DATA / "lasa"


def _find_cli() -> Path:
    env = os.environ.get("PROGUIDE_BIN")
    if env:
        return Path(env)
    targets = []
    if os.environ.get("CARGO_TARGET_DIR"):
        targets.append(Path(os.environ["CARGO_TARGET_DIR"]))
    targets.append(REPO / "target")
    for t in targets:
        for profile in ("debug", "release"):
            p = t / profile / "proguide"
            if p.is_file():
                return p
    return REPO / "target" / "debug" / "proguide"


CLI = _find_cli()


def run_cli(*args: Any) -> subprocess.CompletedProcess:
    """Run the proguide binary; fails the test with its stderr if it fails."""
    if not CLI.is_file():
        pytest.fail(
            f"the proguide binary {CLI} is missing: build it with `cargo build -p proguide-cli` "
            "or set PROGUIDE_BIN"
        )
    r = subprocess.run([str(CLI), *map(str, args)], capture_output=True, text=True)
    if r.returncode != 0:
        pytest.fail(f"proguide {' '.join(map(str, args))} failed:\n{r.stderr}")
    return r


def read_json(path: Path) -> Any:
    with open(path) as f:
        return json.load(f)


def read_csv_demos(path: Path):
    """Demonstrations from a long-format CSV, read with the csv module (not
    with proguide's reader): (dof names, [arrays], [times])."""
    import csv

    import numpy as np

    with open(path, newline="") as f:
        rows = list(csv.reader(f))
    header, body = rows[0], rows[1:]
    assert header[:2] == ["demo", "t"]
    demos: List[list] = []
    times: List[list] = []
    last = None
    for r in body:
        if not r:
            continue
        if r[0] != last:
            demos.append([])
            times.append([])
            last = r[0]
        times[-1].append(float(r[1]))
        demos[-1].append([float(x) for x in r[2:]])
    return header[2:], [np.array(d) for d in demos], [np.array(t) for t in times]
