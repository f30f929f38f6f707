"""Build and run the C reference of ../shared/ref (qref.c, qref_par.c, scale_replay.c); parse
their JSON.

The C sources are read-only in shared/: they are copied into a cache folder (TMAZE_CACHE, else
$XDG_CACHE_HOME/tmaze or ~/.cache/tmaze, under cref/<hash of sources and flags>) and built there
with gcc, once. shared/ is `<repo root>/../shared`, or TMAZE_SHARED.

    from c_reference import run_qref, run_scale
    out = run_qref("maze55.txt", config, threads=2, agents=2)   # DESIGN.md names + the raw "c" dict

From a shell: `python bench/c_reference.py MAZE [--mode M] [--start S] [--table 1|2] [--threads T
--agents A] [--seed N]` prints the normalised result as JSON, or `python bench/c_reference.py
--check` says whether the reference is there and builds.
"""

import hashlib
import json
import os
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent

SOURCES = {
    "qref": (["qref.c", "qref_common.h"], ["-O3", "-march=native", "-ffp-contract=off"], ["-lm"]),
    "qref_par": (
        ["qref_par.c", "qref_common.h"],
        ["-O3", "-march=native", "-ffp-contract=off", "-fopenmp"],
        ["-lm"],
    ),
    "scale_replay": (["scale_replay.c"], ["-O3", "-march=native"], []),
}


class CReferenceMissing(RuntimeError):
    """The C sources or gcc are not there; the message says what to do."""


def shared_dir() -> Path:
    return Path(os.environ.get("TMAZE_SHARED") or REPO.parent / "shared")


def ref_dir() -> Path:
    return shared_dir() / "ref"


def cache_dir() -> Path:
    base = os.environ.get("TMAZE_CACHE") or os.path.join(
        os.environ.get("XDG_CACHE_HOME") or os.path.expanduser("~/.cache"), "tmaze"
    )
    return Path(base) / "cref"


def build(name: str) -> Path:
    """The path of the built binary `name` (qref, qref_par, scale_replay), building it if needed."""
    files, cflags, libs = SOURCES[name]
    src = ref_dir()
    missing = [f for f in files if not (src / f).is_file()]
    if missing:
        raise CReferenceMissing(
            f"C reference not found: {src} lacks {', '.join(missing)} (set TMAZE_SHARED to the "
            "folder holding ref/)"
        )
    cc = os.environ.get("CC", "gcc")
    if shutil.which(cc) is None:
        raise CReferenceMissing(f"C reference needs a C compiler: {cc!r} is not on PATH")
    h = hashlib.sha256(" ".join([cc] + cflags + libs).encode())
    for f in files:
        h.update((src / f).read_bytes())
    folder = cache_dir() / f"{name}-{h.hexdigest()[:12]}"
    binary = folder / name
    if binary.is_file():
        return binary
    folder.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(dir=folder) as tmp:
        for f in files:
            shutil.copy(src / f, tmp)
        out = Path(tmp) / name
        proc = subprocess.run(
            [cc, *cflags, "-o", str(out), files[0], *libs], cwd=tmp, capture_output=True, text=True
        )
        if proc.returncode != 0:
            raise CReferenceMissing(f"building {name} failed:\n{proc.stderr.strip()}")
        os.replace(out, binary)  # atomic: a concurrent build finds a whole binary or none
    return binary


def available() -> str | None:
    """None when every binary builds, else the reason why not."""
    try:
        for name in SOURCES:
            build(name)
    except CReferenceMissing as e:
        return str(e)
    return None


def config_args(config) -> list[str]:
    """qref options of a LearnConfig (episodes, moves, epsilon schedule, heuristic, start)."""
    return [
        "--episodes",
        str(config.episodes),
        "--max-moves",
        str(config.max_moves),
        "--gamma",
        repr(config.gamma),
        "--eps-max",
        repr(config.eps_max),
        "--eps-min",
        repr(config.eps_min),
        "--decay",
        repr(config.decay),
        "--mode",
        config.heuristic,
        "--start",
        config.start,
        "--seed",
        str(config.seed),
    ]


def normalise(c: dict) -> dict:
    """DESIGN.md's names for a qref / qref_par JSON line (the raw line kept under "c")."""
    path = c["greedy_path_len"] if c["greedy_path_len"] >= 0 else None
    spl = c["bfs_len"] if c["bfs_len"] >= 0 else None
    return {
        "episodes": c["episodes_run"],
        "moves": c["total_moves"],
        "learning_time_s": c["learn_time_s"],
        "compile_time_s": 0.0,
        "moves_per_s": c["moves_per_s"],
        "solved": bool(c["greedy_reaches_goal"]),
        "path_length": path,
        "shortest_path_length": spl,
        "optimal": path is not None and path == spl,
        "coverage_pct": c["coverage_pct"],
        "pruned_actions": c["pruned_actions"],
        "threads": c.get("threads", 1),
        "agents": c.get("agents", 1),
        "capped": bool(c.get("capped", False)),
        "c": c,
    }


def _run_json(cmd: list[str], timeout_s: float | None) -> dict:
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout_s)
    if proc.returncode != 0:
        raise RuntimeError(f"{' '.join(cmd)} failed ({proc.returncode}): {proc.stderr.strip()}")
    return json.loads(proc.stdout.strip().splitlines()[-1])


def run_qref(
    maze_path,
    config=None,
    threads: int | None = None,
    agents: int | None = None,
    extra=(),
    timeout_s: float | None = None,
) -> dict:
    """Run qref (threads None) or qref_par (threads/agents given) on a maze file; normalised result.
    `config` is a tmaze LearnConfig (None: qref's defaults, Table I)."""
    par = threads is not None or agents is not None
    binary = build("qref_par" if par else "qref")
    cmd = [str(binary), "--maze", os.fspath(maze_path)]
    if config is not None:
        cmd += config_args(config)
    if par:
        cmd += ["--threads", str(threads or 1), "--agents", str(agents or threads or 1)]
    cmd += list(extra)
    return normalise(_run_json(cmd, timeout_s))


def run_scale(
    n: int,
    replay: int,
    agents: int,
    eps: float,
    trail: int | None = None,
    max_moves: int | None = None,
    timeout_s: float | None = None,
) -> dict:
    """scale_replay on its own n x n perfect maze until 100 % coverage (it gives up after 120 s):
    {"n", "replay", "agents", "free", "moves", "episodes", "coverage", "sec", "mps"}."""
    cmd = [str(build("scale_replay")), str(n), str(replay), str(agents), repr(eps)]
    if trail is not None or max_moves is not None:
        cmd += [str(trail or 4096), str(max_moves or 100000)]
    return _run_json(cmd, timeout_s)


def main(argv=None) -> int:
    import argparse

    p = argparse.ArgumentParser(description="Run the C reference of shared/ref on a maze file.")
    p.add_argument("maze", nargs="?")
    p.add_argument("--check", action="store_true", help="only say whether the reference builds")
    p.add_argument("--table", choices=("1", "2"), default="1")
    p.add_argument("--mode", default="default")
    p.add_argument("--start", default="fixed")
    p.add_argument("--seed", type=int, default=1)
    p.add_argument("--threads", type=int)
    p.add_argument("--agents", type=int)
    a = p.parse_args(argv)
    problem = available()
    if a.check or problem:
        print(problem or f"C reference ready: {ref_dir()} built in {cache_dir()}")
        return 1 if problem else 0
    if not a.maze:
        p.error("MAZE is required")
    extra = ["--table", a.table, "--mode", a.mode, "--start", a.start, "--seed", str(a.seed)]
    out = run_qref(a.maze, threads=a.threads, agents=a.agents, extra=extra)
    print(json.dumps(out))
    return 0


if __name__ == "__main__":
    sys.exit(main())
