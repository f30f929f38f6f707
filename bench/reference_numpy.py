"""Run the plain Python + NumPy reference (tmaze.experiments.numpy_reference) on one maze file and
print its result as JSON: `python bench/reference_numpy.py MAZE [--heuristic H] [--start S]
[--preset table1|table2] [--seed N] [--episodes N] [--move-cap N] [--time-cap S]`."""

import sys

from tmaze.experiments.numpy_reference import learn


def main(argv=None) -> int:
    import argparse
    import json

    from tmaze.core.maze import load
    from tmaze.learning.learner import make_config

    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("maze")
    p.add_argument("--preset", default="table1")
    p.add_argument("--heuristic", default="default")
    p.add_argument("--start", default="fixed")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--episodes", type=int)
    p.add_argument("--move-cap", type=int)
    p.add_argument("--time-cap", type=float)
    a = p.parse_args(argv)
    config = make_config(
        a.preset, heuristic=a.heuristic, start=a.start, seed=a.seed, episodes=a.episodes
    )
    out = learn(load(a.maze), config, move_cap=a.move_cap, time_cap_s=a.time_cap)
    del out["q"], out["mask"]
    print(json.dumps(out))
    return 0


if __name__ == "__main__":
    sys.exit(main())
