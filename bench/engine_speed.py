"""Engine speed: moves/s and learning time of tmaze against the C reference, side by side, same run.

    .venv/bin/python bench/engine_speed.py                 # the full matrix (a few minutes)
    .venv/bin/python bench/engine_speed.py --quick         # only the target workload
    .venv/bin/python bench/engine_speed.py --json speed.json

Workloads (the engine issue): the paper's Table I with all four heuristics on `paper` mazes of sizes
21, 55 and 77; tmaze with threads 1 and 2 and agents 1 and N (--agents); the C reference qref (one
thread) and qref_par (2 threads; 2 agents, and N agents) on the same maze files. Plus the target
workload: default heuristic, a 55 x 55 perfect maze, 300 episodes of Table I, where tmaze should
reach >= 100 M moves/s with 2 threads and >= half the moves/s of the 2-thread C reference.

At the end it prints the ratios against C on the target workload, medians of
--repeats interleaved rounds (default 5): tmaze 1 thread 1 agent vs qref, tmaze 2 threads 8 agents
vs qref_par 2 threads 8 agents (both first-index ties, as the C code), and the default options
(random ties, 8 agents, 2 threads) vs the same qref_par; each per wall second and per CPU-second
(the latter is steadier on a shared machine). The C reference needs ../shared/ref (or TMAZE_SHARED).

Taichi fixes its thread count per ti.init, so every tmaze thread count runs in its own subprocess
(this file with --worker; Taichi starts and compiles once there); the C binaries run as subprocesses
too. Each round runs every configuration once, tmaze and C interleaved, so machine noise hits both;
the tables show medians over --repeats rounds.

`--scale` runs the scale benchmark instead: seconds to full coverage of perfect mazes
of growing size with and without replay (tmaze/experiments/paper.py's `scale` experiment), next to
scale_replay.c in the same run:
`bench/engine_speed.py --scale --scale-sizes 101,201,401 --repeats 1`. `--scale-engines
async,packed` runs the sweep twice: as the experiment defines it (a 120 s learning time limit:
the asynchronous engine, all threads on one run after the other) and without the time limit (the
packed engine: one thread per run, the threads filled with runs), with each sweep's wall time.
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

HEURISTICS = ("default", "greedy", "deadend", "greedy-deadend")
TARGET = "target"  # workload name of the target row
TARGET_MOVES_PER_S = 100e6
TARGET_C_RATIO = 0.5


def workloads(sizes, heuristics, folder: Path, target: bool = True) -> list[dict]:
    """[{name, maze (file path), config overrides}] with the maze files written into `folder`."""
    from tmaze.core.generate import generate
    from tmaze.core.maze import save
    from tmaze.experiments import paper as bench

    out = []
    if target:
        path = folder / "perfect55.txt"
        save(generate(55, 55, kind="perfect", seed=bench.maze_seed(0, 55, 0)), path, "paper")
        out.append(
            dict(
                name=TARGET,
                label="default, perfect 55x55, 300 episodes (target)",
                maze=str(path),
                config=dict(heuristic="default", episodes=300),
            )
        )
    for size in sizes:
        path = folder / f"paper{size}.txt"
        save(generate(size, size, kind="paper", seed=bench.maze_seed(0, size, 0)), path, "paper")
        for h in heuristics:
            out.append(
                dict(
                    name=f"{h}-{size}",
                    label=f"{h}, paper {size}x{size}, Table I",
                    maze=str(path),
                    config=dict(heuristic=h),
                )
            )
    return out


# --------------------------------------------------------------------------------------------------
# tmaze in a subprocess per thread count


def worker(job_file: str) -> int:
    """Run the jobs of one thread count in this process; one JSON line per job on stdout."""
    from tmaze.core.maze import load
    from tmaze.learning.learner import Learner, make_config

    jobs = json.loads(Path(job_file).read_text())
    for job in jobs:
        maze = load(job["maze"])
        config = make_config("table1", **job["config"])
        learner = Learner(maze, config)
        # CPU seconds from the first progress event on (compilation is over by then): on a
        # loaded machine moves per CPU-second is steadier than moves per wall second
        cpu0 = moves0 = None
        for p in learner.run(chunk_s=1.0):
            if cpu0 is None:
                cpu0, moves0 = time.process_time(), p.moves
        cpu_s = time.process_time() - cpu0
        r = learner.result()
        cpu_rate = (r.moves - moves0) / cpu_s if cpu_s > 0 else float("nan")
        print(
            json.dumps(
                dict(
                    id=job["id"],
                    episodes=r.episodes,
                    moves=r.moves,
                    learning_time_s=r.learning_time_s,
                    compile_time_s=r.compile_time_s,
                    moves_per_s=r.moves_per_s,
                    moves_per_cpu_s=cpu_rate,
                    solved=r.solved,
                    optimal=r.optimal,
                    threads=r.threads,
                )
            ),
            flush=True,
        )
    return 0


def run_tmaze(jobs: list[dict], threads: int, folder: Path) -> dict:
    path = folder / f"jobs-t{threads}.json"
    path.write_text(json.dumps(jobs))
    env = dict(os.environ, ENABLE_TAICHI_HEADER_PRINT="0", TI_SKIP_VERSION_CHECK="ON")
    proc = subprocess.run(
        [sys.executable, __file__, "--worker", str(path)], capture_output=True, text=True, env=env
    )
    if proc.returncode != 0:
        raise RuntimeError(f"tmaze worker (threads {threads}) failed:\n{proc.stderr[-3000:]}")
    out = {}
    for line in proc.stdout.splitlines():
        if line.startswith("{"):
            r = json.loads(line)
            out[r.pop("id")] = r
    return out


# --------------------------------------------------------------------------------------------------
# the matrix


def columns(threads_list, agents_list, with_c: bool) -> list[dict]:
    """tmaze with first-index ties (as the C code) for every thread and agent count, plus the
    default options (random ties, four agents per thread) on 2 threads; the C references."""
    cols = [
        dict(key=f"tmaze t{t} a{a}", impl="tmaze", threads=t, agents=a, tie="first")
        for t in threads_list
        for a in agents_list
    ]
    if 2 in threads_list:
        cols.append(dict(key="tmaze t2 a8 random", impl="tmaze", threads=2, agents=8, tie="random"))
    if with_c:
        cols.append(dict(key="C qref", impl="c", threads=None, agents=None))
        par = sorted({2, *(a for a in agents_list if a > 1)})
        cols += [dict(key=f"C par t2 a{a}", impl="c", threads=2, agents=a) for a in par]
    return cols


def measure(loads, cols, repeats: int, folder: Path, log=print) -> dict:
    """{(workload name, column key): [run dicts]} over `repeats` rounds."""
    from tmaze.learning.learner import make_config

    runs = {}
    for rnd in range(repeats):
        t0 = time.monotonic()
        for t in sorted({c["threads"] for c in cols if c["impl"] == "tmaze"}):
            jobs = []
            for w in loads:
                for c in cols:
                    if c["impl"] == "tmaze" and c["threads"] == t:
                        cfg = dict(
                            w["config"], threads=t, agents=c["agents"], seed=rnd, tie_break=c["tie"]
                        )
                        jobs.append(dict(id=f"{w['name']}|{c['key']}", maze=w["maze"], config=cfg))
            for job_id, r in run_tmaze(jobs, t, folder).items():
                name, key = job_id.split("|")
                runs.setdefault((name, key), []).append(r)
        for w in loads:
            config = make_config("table1", **dict(w["config"], seed=rnd + 1))
            for c in cols:
                if c["impl"] != "c":
                    continue
                r = c_reference.run_qref(
                    w["maze"], config, threads=c["threads"], agents=c["agents"]
                )
                raw = r.pop("c")
                r["moves_per_cpu_s"] = r["moves"] / raw["cpu_time_s"] if raw["cpu_time_s"] else 0.0
                runs.setdefault((w["name"], c["key"]), []).append(r)
        log(f"round {rnd + 1}/{repeats} done in {time.monotonic() - t0:.1f} s")
    return runs


def _median(runs, key):
    return statistics.median(r[key] for r in runs) if runs else float("nan")


def render(loads, cols, runs) -> str:
    def table(title, fmt, key):
        head = ["workload"] + [c["key"] for c in cols]
        rows = [
            [w["label"]] + [fmt(_median(runs.get((w["name"], c["key"]), []), key)) for c in cols]
            for w in loads
        ]
        widths = [max(len(x) for x in col) for col in zip(head, *rows, strict=True)]
        lines = [
            title,
            " | ".join(
                h.ljust(wd) if i == 0 else h.rjust(wd)
                for i, (h, wd) in enumerate(zip(head, widths, strict=True))
            ),
        ]
        lines.append("-+-".join("-" * wd for wd in widths))
        for row in rows:
            lines.append(
                " | ".join(
                    x.ljust(wd) if i == 0 else x.rjust(wd)
                    for i, (x, wd) in enumerate(zip(row, widths, strict=True))
                )
            )
        return "\n".join(lines)

    return "\n\n".join(
        [
            table(
                "moves per second, median (M = 10^6)", lambda v: f"{v / 1e6:.1f}M", "moves_per_s"
            ),
            table(
                "learning time [s], median (compilation excluded)",
                lambda v: f"{v:.4f}",
                "learning_time_s",
            ),
            table(
                "moves per CPU-second, median (all threads' CPU time)",
                lambda v: f"{v / 1e6:.1f}M",
                "moves_per_cpu_s",
            ),
            table("moves per run, median", lambda v: f"{v / 1e6:.2f}M", "moves"),
        ]
    )


RATIOS = (
    ("1 thread, 1 agent, first-index ties", "tmaze t1 a1", "C qref"),
    ("2 threads, 8 agents, first-index ties", "tmaze t2 a8", "C par t2 a8"),
    ("2 threads, 8 agents, default random ties", "tmaze t2 a8 random", "C par t2 a8"),
)
"""The ratios against C on the target workload: (what, tmaze column, C column)."""


def ratios(runs) -> tuple[str, dict]:
    """tmaze / C of the medians on the target workload, per wall second and per CPU-second."""
    lines = ["tmaze / C on the target workload (medians; 1.0 = C speed, goal >= 0.9):"]
    facts = {}
    for what, mine, theirs in RATIOS:
        a, b = runs.get((TARGET, mine), []), runs.get((TARGET, theirs), [])
        if not a or not b:
            continue
        wall = _median(a, "moves_per_s") / _median(b, "moves_per_s")
        cpu = _median(a, "moves_per_cpu_s") / _median(b, "moves_per_cpu_s")
        facts[what] = dict(tmaze=mine, c=theirs, wall_ratio=wall, cpu_ratio=cpu)
        lines.append(
            f"  {what:42s} {mine:18s} / {theirs:11s}: {wall:.2f} per wall second, "
            f"{cpu:.2f} per CPU-second"
        )
    return "\n".join(lines), facts


def verdict(runs, cols) -> tuple[str, dict]:
    """The target lines: tmaze's best 2-thread moves/s on the target workload vs 100 M and vs C."""
    best = None
    for c in cols:
        if c["impl"] == "tmaze" and c["threads"] == 2:
            v = _median(runs.get((TARGET, c["key"]), []), "moves_per_s")
            if best is None or v > best[1]:
                best = (c["key"], v)
    c_par = (
        max(
            (_median(runs.get((TARGET, c["key"]), []), "moves_per_s"), c["key"])
            for c in cols
            if c["impl"] == "c" and c["threads"] == 2
        )
        if any(c["impl"] == "c" and c["threads"] == 2 for c in cols)
        else None
    )
    if best is None:
        return "target: no 2-thread tmaze column measured", {}
    facts = {"tmaze_column": best[0], "tmaze_moves_per_s": best[1]}
    lines = [
        "target workload (default, perfect 55x55, 300 episodes of Table I):",
        f"  tmaze 2 threads, best column {best[0]}: {best[1] / 1e6:.1f} M moves/s "
        f"(target >= {TARGET_MOVES_PER_S / 1e6:.0f} M): "
        f"{'met' if best[1] >= TARGET_MOVES_PER_S else 'NOT met'}",
    ]
    if c_par is not None:
        ratio = best[1] / c_par[0] if c_par[0] > 0 else float("nan")
        facts.update(c_column=c_par[1], c_moves_per_s=c_par[0], ratio=ratio)
        lines.append(
            f"  C reference 2 threads, best column {c_par[1]}: {c_par[0] / 1e6:.1f} M moves/s; "
            f"tmaze / C = {ratio:.2f} (target >= {TARGET_C_RATIO}): "
            f"{'met' if ratio >= TARGET_C_RATIO else 'NOT met'}"
        )
    return "\n".join(lines), facts


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description="tmaze engine speed vs the C reference (same run).")
    p.add_argument("--worker", help=argparse.SUPPRESS)
    p.add_argument("--repeats", type=int, default=5, help="rounds; tables show medians (default 5)")
    p.add_argument("--sizes", default="21,55,77", help="paper maze sizes (default 21,55,77)")
    p.add_argument("--heuristics", default=",".join(HEURISTICS))
    p.add_argument("--threads", default="1,2", help="tmaze thread counts (default 1,2)")
    p.add_argument("--agents", default="1,8", help="tmaze agent counts (default 1,8)")
    p.add_argument("--quick", action="store_true", help="only the target workload")
    p.add_argument("--no-c", action="store_true", help="skip the C reference")
    p.add_argument("--json", metavar="FILE", help="write every run and the medians as JSON")
    p.add_argument(
        "--scale",
        action="store_true",
        help="the scale benchmark instead (seconds to full coverage vs size)",
    )
    p.add_argument("--scale-sizes", default="101,201,401", help="for --scale (default 101,201,401)")
    p.add_argument(
        "--scale-engines",
        default="async",
        help="for --scale: async (the experiment's 120 s time limit), packed (no time limit: every "
        "run to full coverage, one thread each), or async,packed (default async)",
    )
    a = p.parse_args(argv)
    if a.worker:
        return worker(a.worker)
    if a.scale:
        return scale_main(a)

    with_c = not a.no_c
    if with_c:
        problem = c_reference.available()
        if problem:
            print(
                f"engine_speed: the C reference is missing, tmaze only: {problem}", file=sys.stderr
            )
            with_c = False
    threads_list = [int(x) for x in a.threads.split(",")]
    agents_list = [int(x) for x in a.agents.split(",")]
    sizes = [] if a.quick else [int(x) for x in a.sizes.split(",")]
    heuristics = [h for h in a.heuristics.split(",") if h]
    cols = columns(threads_list, agents_list, with_c)
    with tempfile.TemporaryDirectory(prefix="tmaze-speed-") as tmp:
        folder = Path(tmp)
        loads = workloads(sizes, heuristics, folder)
        t0 = time.monotonic()
        runs = measure(
            loads,
            cols,
            a.repeats,
            folder,
            log=lambda m: print(f"engine_speed: {m}", file=sys.stderr),
        )
    text = render(loads, cols, runs)
    lines, facts = verdict(runs, cols)
    ratio_lines, facts["ratios"] = ratios(runs)
    print(text + "\n\n" + lines + "\n\n" + ratio_lines)
    print(f"\n{a.repeats} rounds in {time.monotonic() - t0:.0f} s on {os.cpu_count()} cores")
    if a.json:
        from tmaze.core.io import atomic_write
        from tmaze.records.record import machine_info

        data = dict(
            machine=machine_info(),
            target=facts,
            columns=cols,
            workloads=[{k: v for k, v in w.items() if k != "maze"} for w in loads],
            runs=[dict(workload=n, column=k, runs=rs) for (n, k), rs in runs.items()],
        )
        atomic_write(a.json, json.dumps(data, indent=1) + "\n")
    return 0


C_SCALE_AGENTS, C_SCALE_EPS = 64, 0.3
"""scale_replay.c's own settings (constant epsilon; it has no schedule)."""


def scale_main(a) -> int:
    """Seconds to full coverage vs size: tmaze's `scale` experiment (plain vs replay) and
    scale_replay.c (REPLAY 0 and 2) in the same run."""
    from tmaze.batch import experiment_runs as pipeline
    from tmaze.batch.runner import SweepProgress
    from tmaze.core.progress import ProgressLine
    from tmaze.experiments import paper as bench
    from tmaze.records import report

    sizes = [int(x) for x in a.scale_sizes.split(",")]
    records = []
    for engine in a.scale_engines.split(","):
        overrides = dict(time_limit_s=0.0) if engine == "packed" else {}
        specs = bench.plan(("scale",), sizes=sizes, repeats=a.repeats, overrides=overrides)
        t = time.perf_counter()
        runs, _ = pipeline.run_specs(specs, progress=SweepProgress(ProgressLine("scale")))
        wall = time.perf_counter() - t
        learning = sum(r["learning_time_s"] for r in runs)
        engines = ", ".join(sorted({r["engine"] for r in runs}))
        print(report.render_tables(runs))
        print(
            f"{engine}: {len(runs)} runs on the {engines} engine in {wall:.1f} s of wall time "
            f"({learning:.1f} s of learning in all), load average {os.getloadavg()[0]:.1f}\n"
        )
        records += runs
    c_runs = []
    if not a.no_c:
        problem = c_reference.available()
        if problem:
            print(f"engine_speed: the C reference is missing: {problem}", file=sys.stderr)
        else:
            rows = []
            for n in sizes:
                # plain updates (REPLAY 0) take minutes from 401 up: only where they finish
                for replay in (0, 2) if n <= 201 else (2,):
                    r = c_reference.run_scale(n, replay, C_SCALE_AGENTS, C_SCALE_EPS)
                    c_runs.append(r)
                    rows.append(
                        f"{n:>6} | {replay:>6} | {r['sec']:>8.2f} | {r['moves'] / 1e6:>9.1f} | "
                        f"{r['coverage']:>8.2f} | {r['mps']:>7.1f}"
                    )
            print(
                f"scale_replay.c (its own maze of each size, {C_SCALE_AGENTS} agents, constant eps "
                f"{C_SCALE_EPS}; one thread; gives up at 120 s)"
            )
            print("  size | replay |  time[s] | moves [M] | cover[%] | M mv/s")
            print("\n".join(rows))
    if a.json:
        from tmaze.core.io import atomic_write

        atomic_write(a.json, json.dumps(dict(tmaze=records, c=c_runs), indent=1) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
