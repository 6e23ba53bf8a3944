"""Monte Carlo studies of vtol-sitl on a Ray cluster.

    python -m vtol_sitl.montecarlo SCENARIO_OR_TEST --runs N --seed S [--ray ADDRESS] [--out DIR]

The study is the one ``vtol-sitl montecarlo`` flies locally, with the same options. It is
split into contiguous shards of flights; each shard is a Ray task that runs the
``vtol-sitl`` binary on its worker (``montecarlo ... --shard A:B --rows FILE --jobs 1``) and
returns the rows; the driver then has the binary merge them (``--merge``) into the same
records as a local run: runs.csv, summary.json and the plots, identical for the same seed,
since run i's draw depends on (seed, i) only and the summary on the rows alone.

Ray does the scheduling, the transport and the retries; nothing here is a scheduler. The
workers need the ``vtol-sitl`` binary (``--binary``, default: ``vtol-sitl`` on PATH) and
see the study's files through Ray's ``working_dir`` runtime environment (the current
directory, without build outputs, is shipped to them), so paths are given relative to it.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

# Never shipped to the workers: build outputs, records, virtual environments, git.
EXCLUDES = ["target", "flights", ".git", ".venv", ".venv-*", "*.tlog", "__pycache__"]


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    p = argparse.ArgumentParser(prog="python -m vtol_sitl.montecarlo", description=__doc__.split("\n\n")[0])
    p.add_argument("file", help="scenario or flight test file, relative to the working directory")
    p.add_argument("--ray", dest="address", default=None,
                   help="Ray cluster address (ray://HOST:10001 or HOST:6379); default: a local cluster")
    p.add_argument("--num-cpus", type=int, default=None, help="CPUs of the local cluster (no --ray)")
    p.add_argument("--binary", default="vtol-sitl", help="the vtol-sitl binary on the workers (default: on PATH)")
    p.add_argument("--shards", type=int, default=None, help="tasks (default: 4 per CPU of the cluster)")
    p.add_argument("--out", default=None, help="where the records go (default: the binary's)")
    p.add_argument("--working-dir", default=".", help="shipped to the workers as Ray's working_dir")
    # The study's own options, passed on to the binary as they are.
    for flag in ("--runs", "--seed", "--interval", "--vehicle", "--controller", "--band"):
        p.add_argument(flag, default=None)
    p.add_argument("--limit", action="append", default=[])
    p.add_argument("--param", action="append", default=[])
    p.add_argument("--estimator", action="store_true")
    return p.parse_args(argv)


def study_options(ns: argparse.Namespace) -> list[str]:
    """The options that define the study, for every call of the binary."""
    out: list[str] = []
    for name in ("runs", "seed", "interval", "vehicle", "controller", "band"):
        v = getattr(ns, name)
        if v is not None:
            out += [f"--{name}", str(v)]
    for v in ns.limit:
        out += ["--limit", v]
    for v in ns.param:
        out += ["--param", v]
    if ns.estimator:
        out.append("--estimator")
    return out


def plan(binary: str, file: str, options: list[str]) -> dict:
    """The study's size, from the binary (``--plan``)."""
    r = subprocess.run([binary, "montecarlo", file, *options, "--plan"], capture_output=True, text=True)
    if r.returncode != 0:
        raise SystemExit(f"vtol_sitl.montecarlo: {r.stderr.strip() or r.stdout.strip()}")
    return json.loads(r.stdout)


def shards(flights: int, count: int) -> list[tuple[int, int]]:
    """``count`` contiguous ranges covering 0..flights, as even as can be."""
    count = max(1, min(count, flights))
    edges = [flights * i // count for i in range(count + 1)]
    return [(a, b) for a, b in zip(edges, edges[1:]) if a < b]


def fly_shard(binary: str, file: str, options: list[str], start: int, end: int) -> str:
    """Flies flights start..end with the binary here; returns their rows (CSV text)."""
    with tempfile.TemporaryDirectory() as d:
        rows = os.path.join(d, "rows.csv")
        r = subprocess.run(
            [binary, "montecarlo", file, *options, "--shard", f"{start}:{end}", "--rows", rows, "--jobs", "1"],
            capture_output=True, text=True,
        )
        if r.returncode != 0:
            raise RuntimeError(f"shard {start}:{end}: {r.stderr.strip()}")
        return Path(rows).read_text()


def run(ns: argparse.Namespace) -> int:
    try:
        import ray
    except ImportError:
        print("vtol_sitl.montecarlo: Ray is not installed (pip install 'ray[default]' or ./python[ray])", file=sys.stderr)
        return 2
    options = study_options(ns)
    size = plan(ns.binary, ns.file, options)
    runtime_env = {"working_dir": ns.working_dir, "excludes": EXCLUDES}
    if ns.address:
        ray.init(address=ns.address, runtime_env=runtime_env)
    else:
        ray.init(num_cpus=ns.num_cpus, runtime_env=runtime_env, include_dashboard=False)
    try:
        cpus = int(ray.cluster_resources().get("CPU", 1))
        parts = shards(size["flights"], ns.shards or 4 * cpus)
        task = ray.remote(num_cpus=1)(fly_shard)
        futures = [task.remote(ns.binary, ns.file, options, a, b) for a, b in parts]
        texts = ray.get(futures)
    finally:
        ray.shutdown()
    with tempfile.TemporaryDirectory() as d:
        files = []
        for i, text in enumerate(texts):
            f = os.path.join(d, f"shard-{i:05}.csv")
            Path(f).write_text(text)
            files.append(f)
        merge = [ns.binary, "montecarlo", ns.file, *options, "--merge", *files]
        if ns.out:
            merge += ["--out", ns.out]
        return subprocess.run(merge).returncode


def main(argv: list[str] | None = None) -> int:
    return run(parse_args(argv))


if __name__ == "__main__":
    sys.exit(main())
