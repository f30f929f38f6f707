"""The paper's algorithm the way its authors implemented it: plain Python + NumPy, one agent.

Written from the paper ("Q-Learning based Maze Navigation", Algorithms 1 and 2, Section IV) and
docs/algorithm.md, independently of tmaze's engine: a yardstick for `tmaze bench --reference`
(speed) and a second opinion on behaviour (tests compare its converged Q with 100 * gamma^d
from BFS).

- Q is a dense (H, W, 4) float64 array; actions up, down, left, right; an action exists iff it
  leads into a free cell (the "ragged Q-table" as a mask). A removed or missing action holds -1,
  below every real value (which are >= 0), so max / argmax over the four slots are over the
  existing actions.
- Episode e: epsilon = eps_min + (eps_max - eps_min) * exp(-decay * e); with probability epsilon a
  uniformly random existing action, else argmax Q (first index on ties, as numpy's argmax).
- Reward `reward` (100) on entering the goal, else 0; Q(s,a) <- Q(s,a) + alpha * (r + gamma *
  max Q(s') - Q(s,a)), which for alpha = 1 is the paper's eq. 2. An episode ends at the goal or
  after max_moves.
- Dead-end pruning: the agent stepped s -> d and now straight back d -> s, and d has exactly one
  existing action left: s -> d is removed for good and this step's update is skipped.
- Greedy: after an episode, stop once Q(start, .) has a non-zero value (fixed start only).
- Start: fixed (the maze's start) or varied (uniform over free cells other than the goal, per
  episode).

Usage: `learn(maze, config, move_cap=None, time_cap_s=None) -> dict`; from a shell
`python bench/reference_numpy.py MAZE [--preset table1|table2] [--heuristic H] [--seed N] ...`.
It lives in the package (not in bench/) so that `tmaze bench --reference` works in a regular
install.
"""

import math
import random
import time

import numpy as np

from tmaze.core.maze import Action

# the action codes (and so the mask bits) are tmaze's convention: up, down, left, right
DR = tuple(action.offset[0] for action in Action)
DC = tuple(action.offset[1] for action in Action)


def action_mask(grid: np.ndarray) -> np.ndarray:
    """(H, W, 4) bool: action a from (r, c) leads into a free cell (off the grid is wall)."""
    free = np.asarray(grid) != 0
    h, w = free.shape
    padded = np.zeros((h + 2, w + 2), dtype=bool)
    padded[1:-1, 1:-1] = free
    mask = np.zeros((h, w, 4), dtype=bool)
    mask[..., 0] = padded[0:-2, 1:-1]  # up
    mask[..., 1] = padded[2:, 1:-1]  # down
    mask[..., 2] = padded[1:-1, 0:-2]  # left
    mask[..., 3] = padded[1:-1, 2:]  # right
    mask &= free[..., None]
    return mask


def greedy_walk(q: np.ndarray, mask: np.ndarray, start, goal, limit: int):
    """Length of the argmax path from `start` to `goal` within `limit` moves, or None."""
    r, c = start
    for k in range(limit + 1):
        if (r, c) == goal:
            return k
        if not mask[r, c].any():
            return None
        a = int(np.argmax(q[r, c]))
        r, c = r + DR[a], c + DC[a]
    return None


def coverage_pct(q: np.ndarray, mask: np.ndarray, grid: np.ndarray, goal) -> float:
    """% of free cells other than the goal whose argmax path reaches the goal (memoised walks)."""
    free = np.asarray(grid) != 0
    state = {goal: True}
    cells = [tuple(map(int, rc)) for rc in np.argwhere(free) if tuple(rc) != goal]
    for cell in cells:
        walk, seen = [], set()
        s = cell
        while s not in state and s not in seen:
            seen.add(s)
            walk.append(s)
            if not mask[s].any():
                break
            a = int(np.argmax(q[s]))
            s = (s[0] + DR[a], s[1] + DC[a])
        ok = state.get(s, False)  # a cycle or a cell with no action: fails
        for w in walk:
            state[w] = ok
    if not cells:
        return 0.0
    return 100.0 * sum(state[c] for c in cells) / len(cells)


def learn(maze, config, move_cap: int | None = None, time_cap_s: float | None = None) -> dict:
    """Learn `maze` (tmaze.core.maze.Maze) with `config` (tmaze.core.config.LearnConfig;
    agents, threads and tie_break are ignored: one agent, first-index ties). Stops early
    (capped=True) once `move_cap` moves or `time_cap_s` seconds of learning are spent."""
    grid = np.asarray(maze.grid)
    h, w = grid.shape
    goal = tuple(maze.goal)
    start = tuple(maze.start)
    exists = action_mask(grid)
    q = np.where(exists, 0.0, -1.0)
    n_actions = exists.sum(axis=2)
    starts = [tuple(map(int, rc)) for rc in np.argwhere(grid != 0) if tuple(rc) != goal]
    rng = random.Random(config.seed)
    gamma, alpha, reward = float(config.gamma), float(config.alpha), float(config.reward)
    deadend = config.heuristic in ("deadend", "greedy-deadend")
    greedy = config.heuristic in ("greedy", "greedy-deadend")
    varied = config.start == "varied"
    max_moves = int(config.max_moves)
    cap = move_cap if move_cap is not None else -1

    moves = episodes = pruned = 0
    capped = False
    t0 = time.perf_counter()
    for e in range(int(config.episodes)):
        eps = config.eps_min + (config.eps_max - config.eps_min) * math.exp(-config.decay * e)
        r, c = rng.choice(starts) if varied else start
        prev = None
        episodes += 1
        for _ in range(max_moves):
            if rng.random() < eps:
                a = rng.choice(np.flatnonzero(exists[r, c]).tolist())
            else:
                a = int(np.argmax(q[r, c]))
            r2, c2 = r + DR[a], c + DC[a]
            moves += 1
            if deadend and (r2, c2) == prev and n_actions[r, c] == 1 and (r, c) != goal:
                # Stepped into (r, c) and straight back: (r, c) is a dead end, cut the way into it.
                b = a ^ 1
                exists[r2, c2, b] = False
                n_actions[r2, c2] -= 1
                q[r2, c2, b] = -1.0
                pruned += 1
            else:
                target = (reward if (r2, c2) == goal else 0.0) + gamma * max(q[r2, c2].max(), 0.0)
                q[r, c, a] += alpha * (target - q[r, c, a])
            prev = (r, c)
            r, c = r2, c2
            if (r, c) == goal:
                break
            if moves == cap:
                capped = True
                break
        if capped:
            break
        if time_cap_s is not None and time.perf_counter() - t0 > time_cap_s:
            capped = e + 1 < config.episodes
            break
        if greedy and (q[start] > 0).any():
            break
    learning_time_s = time.perf_counter() - t0

    free_cells = int(np.count_nonzero(grid))
    path_length = greedy_walk(q, exists, start, goal, free_cells)
    return {
        "episodes": episodes,
        "moves": moves,
        "learning_time_s": learning_time_s,
        "moves_per_s": moves / learning_time_s if learning_time_s > 0 else 0.0,
        "solved": path_length is not None,
        "path_length": path_length,
        "coverage_pct": coverage_pct(q, exists, grid, goal),
        "pruned_actions": pruned,
        "capped": capped,
        "q": q,
        "mask": exists,
    }
