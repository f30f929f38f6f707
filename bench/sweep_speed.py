"""Sweep speed: `tmaze bench` sweeps (packed engine) against the 2-thread C reference, same run.

    .venv/bin/python bench/sweep_speed.py                  # sizes 10:55 and Figures 3 + 4, 3 rounds
    .venv/bin/python bench/sweep_speed.py --rounds 1 --workloads figures
    .venv/bin/python bench/sweep_speed.py --old     # also the old path (one async run at a time)
    .venv/bin/python bench/sweep_speed.py --baseline /tmp/old   # also the tmaze/ of /tmp/old

The yardstick: a sweep's total moves / its wall time, against the moves/s of qref_par
(../shared/ref, built by c_reference.py) on one long run, the engine's target workload (Table I,
default heuristic, a perfect 55 x 55 maze, 300 episodes), --threads T --agents A. Target
>= 0.8x, moonshot 1.0x. Workloads: `sizes` = `tmaze bench --sizes 10:55` (1,380 runs), `figures` =
`tmaze bench` (Figures 3 + 4 at the paper's sizes, 260 runs). `--c-sweep` also runs each
workload's own runs (same mazes, configs and seeds) through single-threaded qref, --threads
processes at a time: how fast C itself goes on the sweep's workload, against its best run.

Every sweep runs in a fresh subprocess (this file with --worker; Taichi starts once there, and its
compile time is reported apart); wall is the sweep's own, without the process start. Each round
runs the C reference and every sweep once, interleaved, so machine noise hits all of them; the
table shows medians over the rounds. `--baseline DIR` also times, in the same rounds, the tmaze
package of another tree (e.g. `git worktree add /tmp/old COMMIT`): before/after figures that
share their C reference and machine noise. Output: one table on stdout, `--json FILE` for the raw
figures. For the packed engine, "in launches" is the wall time of its learning launches (the rest
is Python between them and Taichi's start before them) and their moves per second against C.
"""

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
import c_reference  # noqa: E402  (a sibling script, not a package)

WORKLOADS = {"sizes": list(range(10, 56)), "figures": None}
TARGET, MOONSHOT = 0.8, 1.0


def worker(workload: str, engine: str, threads: int, agents: int) -> dict:
    """One sweep in this process: plan `tmaze bench`'s runs, learn them all, time the sweep."""
    try:
        from tmaze.experiments import paper as bench
    except ImportError:  # a --baseline tree from before the layer folders
        from tmaze import bench

    overrides = dict(threads=threads, agents=agents or None)
    specs = bench.plan(bench.PAPER_EXPERIMENTS, sizes=WORKLOADS[workload], overrides=overrides)
    t, cpu = time.perf_counter(), cpu_seconds()
    try:
        from tmaze.batch import experiment_runs as pipeline
        from tmaze.batch import run_payload
    except ImportError:  # a --baseline tree from before the batch pipeline
        runner = bench.learn_tmaze if engine == "async" else None
        result = bench.sweep(specs, runner=runner)
    else:  # the batch executors: the packed engine, or the asynchronous one job after the other
        records, result = pipeline.run_specs(
            specs, run_job=run_payload if engine == "async" else None
        )
        result.records = records
    wall, cpu = time.perf_counter() - t, cpu_seconds() - cpu
    records = result.records
    compile_s = result.compile_time_s
    if compile_s is None:
        compile_s = sum(r["compile_time_s"] for r in records)
    return dict(
        workload=workload,
        engine=engine,
        threads=threads,
        runs=len(records),
        moves=sum(r["moves"] for r in records),
        wall_s=wall,
        cpu_s=cpu,
        compile_s=compile_s,
        launch_s=getattr(result, "launch_time_s", None),  # a --baseline tree may not say
    )


def cpu_seconds() -> float:
    """CPU seconds of this process and of its children waited for (a sweep's maze maker)."""
    t = os.times()
    return t.user + t.system + t.children_user + t.children_system


def run_worker(workload: str, engine: str, threads: int, agents: int, tree=None) -> dict:
    """One sweep in a fresh process; `tree`: a folder whose tmaze package it imports instead;
    `agents` 0: the experiments' own."""
    cmd = [sys.executable, __file__, "--worker", workload, engine, str(threads), str(agents)]
    env = dict(os.environ, PYTHONPATH=tree) if tree else None
    proc = subprocess.run(cmd, capture_output=True, text=True, env=env)
    if proc.returncode != 0:
        raise RuntimeError(f"{' '.join(cmd)} failed: {proc.stderr.strip()[-2000:]}")
    return json.loads(proc.stdout.strip().splitlines()[-1])


def c_best_run(folder: Path, threads: int, agents: int) -> dict:
    """qref_par on the engine's target workload (bench/engine_speed.py: default heuristic, a
    perfect 55 x 55 maze, 300 episodes of Table I): a long run, at the C reference's best rate."""
    from tmaze.core.generate import generate
    from tmaze.core.maze import save
    from tmaze.experiments import paper as bench
    from tmaze.learning.learner import make_config

    path = folder / "perfect55.txt"
    if not path.exists():
        save(generate(55, 55, kind="perfect", seed=bench.maze_seed(0, 55, 0)), path, "paper")
    config = make_config("table1", heuristic="default", episodes=300, tie_break="first")
    return c_reference.run_qref(path, config, threads=threads, agents=agents)


def c_sweep(workload: str, folder: Path, threads: int) -> dict:
    """The same runs as the sweep (its plan: mazes, configs, seeds) through single-threaded qref,
    `threads` processes at a time: what C itself makes of this workload. Its moves differ (its
    own random stream and float values), so its rate, not its time, is what compares."""
    from concurrent.futures import ThreadPoolExecutor

    from tmaze.core.maze import save
    from tmaze.experiments import paper as bench
    from tmaze.experiments.maze_prep import make_maze

    specs = bench.plan(bench.PAPER_EXPERIMENTS, sizes=WORKLOADS[workload])
    paths = {}
    for spec in specs:
        if spec.maze_key() not in paths:
            paths[spec.maze_key()] = folder / f"sweep{len(paths)}.txt"
            save(make_maze(spec), paths[spec.maze_key()], "paper")
    t = time.perf_counter()
    with ThreadPoolExecutor(threads) as pool:
        runs = list(pool.map(lambda s: c_reference.run_qref(paths[s.maze_key()], s.config), specs))
    wall = time.perf_counter() - t
    moves = sum(r["moves"] for r in runs)
    cpu = sum(r["c"]["cpu_time_s"] for r in runs)
    return dict(workload=workload, runs=len(runs), moves=moves, wall_s=wall, cpu_s=cpu)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--workloads", default="sizes,figures", help="comma list of: sizes, figures")
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--c-agents", type=int, default=2, help="qref_par --agents (default 2)")
    ap.add_argument(
        "--c-sweep",
        action="store_true",
        help="also run the sweep's own runs through qref, --threads processes at a time",
    )
    ap.add_argument("--old", action="store_true", help="also time the old one-run-at-a-time path")
    ap.add_argument("--baseline", help="also time the tmaze package of this tree (before/after)")
    ap.add_argument("--json", help="write the raw measurements here")
    ap.add_argument(
        "--agents",
        type=int,
        default=0,
        help="agents per run of every sweep (default: the experiments' own, one in the paper's "
        "protocol; a --baseline tree from before it ran 8)",
    )
    ap.add_argument("--worker", nargs=4, help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.worker:
        workload, engine, threads, agents = args.worker
        print(json.dumps(worker(workload, engine, int(threads), int(agents))))
        return 0
    missing = c_reference.available()
    if missing:
        print(f"sweep_speed: {missing}", file=sys.stderr)
        return 2
    workloads = [w.strip() for w in args.workloads.split(",")]
    engines = ["packed"] + (["async"] if args.old else []) + (["baseline"] if args.baseline else [])
    rows = {"c": []}
    with tempfile.TemporaryDirectory() as tmp:
        for _ in range(args.rounds):
            rows["c"].append(c_best_run(Path(tmp), args.threads, args.c_agents))
            for w in workloads:
                if args.c_sweep:
                    rows.setdefault(("c-sweep", w), []).append(c_sweep(w, Path(tmp), args.threads))
                for e in engines:
                    tree = args.baseline if e == "baseline" else None
                    engine = "packed" if e == "baseline" else e
                    row = run_worker(w, engine, args.threads, args.agents, tree)
                    rows.setdefault((w, e), []).append(dict(row, engine=e))
    print(table(rows, args))
    if args.json:
        with open(args.json, "w") as f:
            json.dump(
                {"c": rows["c"], "sweeps": [v for k, vs in rows.items() if k != "c" for v in vs]},
                f,
                indent=1,
            )
    return 0


def table(rows, args) -> str:
    c_rate = statistics.median(r["moves_per_s"] for r in rows["c"])
    c_cpu = statistics.median(r["moves"] / r["c"]["cpu_time_s"] for r in rows["c"])
    out = [
        f"qref_par --threads {args.threads} --agents {args.c_agents}, default, perfect 55x55, "
        f"300 episodes: {c_rate / 1e6:.1f} M moves/s, {c_cpu / 1e6:.1f} M moves per CPU-s "
        f"(median of {len(rows['c'])})",
        "",
        "workload | engine | runs | moves | wall s | compile s | M moves/s | x C | "
        "M moves/CPU-s | x C per CPU-s | in launches s | x C in launches",
    ]
    for key, rs in rows.items():
        if key == "c" or key[0] == "c-sweep":
            continue
        wall = statistics.median(r["wall_s"] for r in rs)
        rate = statistics.median(r["moves"] / r["wall_s"] for r in rs)
        per_cpu = statistics.median(r["moves"] / r["cpu_s"] for r in rs)
        compile_s = statistics.median(r["compile_s"] for r in rs)
        launches = "- | -"
        if rs[0].get("launch_s"):  # the packed engine: the rest of the wall is Python and Taichi
            launch_s = statistics.median(r["launch_s"] for r in rs)
            in_launches = statistics.median(r["moves"] / r["launch_s"] for r in rs)
            launches = f"{launch_s:.1f} | {in_launches / c_rate:.2f}"
        out.append(
            f"{key[0]} | {key[1]} | {rs[0]['runs']} | {rs[0]['moves'] / 1e9:.3f} G | "
            f"{wall:.1f} | {compile_s:.2f} | {rate / 1e6:.1f} | {rate / c_rate:.2f} | "
            f"{per_cpu / 1e6:.1f} | {per_cpu / c_cpu:.2f} | {launches}"
        )
    for key, rs in rows.items():
        if key[0] == "c-sweep":
            wall = statistics.median(r["wall_s"] for r in rs)
            rate = statistics.median(r["moves"] / r["wall_s"] for r in rs)
            per_cpu = statistics.median(r["moves"] / r["cpu_s"] for r in rs)
            out.append(
                f"{key[1]} | qref x {args.threads} processes | {rs[0]['runs']} | "
                f"{rs[0]['moves'] / 1e9:.3f} G | {wall:.1f} | 0 | {rate / 1e6:.1f} | "
                f"{rate / c_rate:.2f} | {per_cpu / 1e6:.1f} (learning only) | "
                f"{per_cpu / c_cpu:.2f} | - | -"
            )
    out.append(
        f"\ntarget {TARGET}x C (wall), moonshot {MOONSHOT}x; the per-CPU-second ratio "
        f"is the one that survives a loaded machine; medians of {args.rounds} rounds, "
        f"load average at the end {os.getloadavg()[0]:.1f}"
    )
    return "\n".join(out)


if __name__ == "__main__":
    sys.exit(main())
