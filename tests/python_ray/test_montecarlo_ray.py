"""The Monte Carlo study through the Ray driver (``python -m vtol_sitl.montecarlo``) on a
local Ray cluster of 2 CPUs: 200 flights split into Ray tasks, each running the vtol-sitl
binary, merged into records identical to the local (rayon) run's for the same seed."""

import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
BIN = os.environ.get("VTOL_SITL_BIN", str(ROOT / "target" / "release" / "vtol-sitl"))

try:
    import ray  # noqa: F401

    RAY = None
except ImportError as e:  # the reason is printed by pytest -rs (scripts/test passes it)
    RAY = f"Ray is not installed for Python {sys.version.split()[0]} ({e}): no wheel for this machine?"

# 100 runs at each of two intervals between the releases: 200 flights.
STUDY = ["mission/scenarios/paper-staggered.toml", "--runs", "100", "--interval", "21:22:1", "--seed", "7"]


@pytest.mark.skipif(RAY is not None, reason=RAY or "")
def test_ray_gives_the_local_runs_records(tmp_path):
    local, on_ray = tmp_path / "local", tmp_path / "ray"
    subprocess.run([BIN, "montecarlo", *STUDY, "--out", str(local)], cwd=ROOT, check=True,
                   stdout=subprocess.DEVNULL)
    env = dict(os.environ, PYTHONPATH=str(ROOT / "python"), RAY_USAGE_STATS_ENABLED="0")
    r = subprocess.run(
        [sys.executable, "-m", "vtol_sitl.montecarlo", *STUDY, "--binary", BIN, "--num-cpus", "2",
         "--out", str(on_ray)],
        cwd=ROOT, env=env, capture_output=True, text=True, timeout=600,
    )
    assert r.returncode == 0, r.stderr[-3000:]
    assert "200 flights" in r.stdout and "merged" in r.stdout, r.stdout
    for f in ("summary.json", "runs.csv"):
        assert (on_ray / f).read_bytes() == (local / f).read_bytes(), f
    # Both intervals flown, each with its 100 runs.
    assert (local / "runs.csv").read_text().count("\n") == 201
