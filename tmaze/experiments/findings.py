"""Were the paper's findings reproduced? Each one checked against result records, with its numbers.

The findings are the ones the paper draws from its Figures 3 and 4 (`../shared/paper.txt`):

* Figure 3, at the largest size: the heuristics in the order default > dead-end > greedy >
  greedy + dead-end, and greedy at least 3x faster than default;
* learning time grows with size (every curve of both figures);
* Figure 4: a varied start learns faster than a fixed one at every size, reaches the goal from at
  least as many states at every size, and both reach it from about 99 % of the states (a mean of at
  least 98.5 %) from size 15 up.

The work of a run is measured in moves: with one agent per run it is what the paper's time
measured (its code's time per move is constant), and unlike seconds it does not depend on the
machine, so a record's verdict is the same everywhere. Work is the median over repeats (as the
tables), coverage the mean (as the paper averages). `paper_findings(records)` takes records only,
so `tmaze bench` and `tmaze report` print the same block; findings whose runs are missing (an
experiment not run, no size from 15 up) are left out.
"""

import numpy as np

from tmaze.experiments.paper_curves import PAPER, SIZES
from tmaze.records import report

FIG3_ORDER = ("default", "deadend", "greedy", "greedy-deadend")
GREEDY_SPEEDUP = 3.0
GROWTH_CORRELATION = 0.9
"""A curve grows with size when its rank correlation with size is at least this."""
ABOUT_99_PCT = 98.5
COVERAGE_FROM_SIZE = 15

MARKS = {True: "\u2714", False: "\u2718"}
ASCII_MARKS = {True: "ok", False: "NO"}


def _paper_value(experiment, metric, variant, size):
    values = PAPER.get(experiment, {}).get(metric, {}).get(variant)
    if values is None or size not in SIZES[experiment]:
        return None
    return values[SIZES[experiment].index(size)]


def _millions(moves: float) -> str:
    return f"{moves / 1e6:.2f} M"


def _curves(g, metric, reduce=report.median) -> dict:
    """{variant: {size: value}} of a group's tmaze runs."""
    return {
        v: dict(zip(xs, ys, strict=True)) for v, xs, ys in report.series(g, metric, reduce=reduce)
    }


def _ranks(values) -> np.ndarray:
    """Ranks from 1, ties given their mean rank."""
    values = np.asarray(values, dtype=float)
    order = np.argsort(values, kind="stable")
    ranks = np.empty(len(values))
    ranks[order] = np.arange(1, len(values) + 1)
    for v in np.unique(values):
        same = values == v
        ranks[same] = ranks[same].mean()
    return ranks


def rank_correlation(xs, ys) -> float:
    """Spearman's rank correlation of xs and ys (1: ys rise with xs at every step); NaN when
    either is constant."""
    rx, ry = _ranks(xs), _ranks(ys)
    if rx.std() == 0 or ry.std() == 0:
        return float("nan")
    return float(np.corrcoef(rx, ry)[0, 1])


def _finding(fid, figure, claim, ok, numbers, **data) -> dict:
    return {
        "id": fid,
        "figure": figure,
        "claim": claim,
        "reproduced": bool(ok),
        "numbers": numbers,
        **data,
    }


def _figure3(g) -> list[dict]:
    work = _curves(g, "moves")
    seconds = _curves(g, "learning_time_s")
    if not all(v in work for v in FIG3_ORDER):
        return []
    common = set.intersection(*(set(work[v]) for v in FIG3_ORDER))
    if not common:
        return []
    size = max(common)
    out = []
    values = [work[v][size] for v in FIG3_ORDER]
    chain = _millions(values[0])
    for a, b in zip(values, values[1:], strict=False):
        chain += f" {'>' if a > b else '<' if a < b else '='} {_millions(b)}"
    paper = [_paper_value("heuristics", "learning_time_s", v, size) for v in FIG3_ORDER]
    paper_text = f" (paper {' > '.join(f'{p:.3g}' for p in paper)} s)" if None not in paper else ""
    out.append(
        _finding(
            "fig3-order",
            "3",
            f"order at {size}: {' > '.join(FIG3_ORDER)}",
            all(a > b for a, b in zip(values, values[1:], strict=False)),
            f"{chain} moves{paper_text}",
            size=size,
            moves=dict(zip(FIG3_ORDER, values, strict=True)),
        )
    )
    ratio = work["default"][size] / work["greedy"][size] if work["greedy"][size] else float("inf")
    t_default, t_greedy = seconds["default"][size], seconds["greedy"][size]
    t_ratio = f"; {t_default / t_greedy:.1f}x in seconds" if t_greedy > 0 else ""
    p_default, p_greedy = paper[0], paper[2]
    p_ratio = f"; paper {p_default / p_greedy:.1f}x" if None not in (p_default, p_greedy) else ""
    out.append(
        _finding(
            "fig3-greedy-speedup",
            "3",
            f"greedy at least {GREEDY_SPEEDUP:g}x faster than default at {size}",
            ratio >= GREEDY_SPEEDUP,
            f"{ratio:.2f}x ({_millions(work['default'][size])} / "
            f"{_millions(work['greedy'][size])} moves{t_ratio}{p_ratio})",
            size=size,
            ratio=ratio if np.isfinite(ratio) else None,  # JSON has no Infinity
        )
    )
    return out


def _growth(groups) -> list[dict]:
    """Every curve of the paper's experiments present: its rank correlation with size."""
    curves = []
    for exp in ("heuristics", "init"):
        if exp in groups:
            for v, by_size in _curves(groups[exp], "moves").items():
                if len(by_size) >= 2:
                    sizes = sorted(by_size)
                    ys = [by_size[s] for s in sizes]
                    curves.append((exp, v, sizes, ys, rank_correlation(sizes, ys)))
    if not curves:
        return []
    # NaN (a constant curve) fails the check
    lowest = min(curves, key=lambda c: c[4] if np.isfinite(c[4]) else -2.0)
    ok = all(np.isfinite(c[4]) and c[4] >= GROWTH_CORRELATION for c in curves)
    falls = sum(b < a for c in curves for a, b in zip(c[3], c[3][1:], strict=False))
    steps = sum(len(c[3]) - 1 for c in curves)
    growth = []
    for exp, variant in (("heuristics", "default"), ("init", "fixed")):
        c = next((c for c in curves if c[0] == exp and c[1] == variant), None)
        if c and c[3][0] > 0:
            growth.append(f"{variant} x{c[3][-1] / c[3][0]:.0f} from {c[2][0]} to {c[2][-1]}")
    corr = f"{lowest[4]:.2f}" if np.isfinite(lowest[4]) else "undefined"
    if not np.isfinite(lowest[4]) or round(lowest[4], 2) < 1:  # name a curve that lags
        corr += f" ({lowest[1]})"
    return [
        _finding(
            "growth",
            "3+4",
            "time grows with size, every curve",
            ok,
            f"{len(curves)} curves, rank correlation with size >= {GROWTH_CORRELATION:g}: "
            f"lowest {corr}; falls at {falls} of {steps} steps"
            + (f"; {', '.join(growth)}" if growth else ""),
            lowest_correlation=lowest[4] if np.isfinite(lowest[4]) else None,
        )
    ]


def _figure4(g) -> list[dict]:
    work = _curves(g, "moves")
    coverage = _curves(g, "coverage_pct", reduce=np.mean)
    if "fixed" not in work or "varied" not in work:
        return []
    sizes = sorted(set(work["fixed"]) & set(work["varied"]))
    if not sizes:
        return []
    big = sizes[-1]
    faster = [s for s in sizes if work["varied"][s] < work["fixed"][s]]
    p_fixed = _paper_value("init", "learning_time_s", "fixed", big)
    p_varied = _paper_value("init", "learning_time_s", "varied", big)
    paper = f"; paper {p_varied:.3g} vs {p_fixed:.3g} s" if None not in (p_fixed, p_varied) else ""
    out = [
        _finding(
            "fig4-varied-faster",
            "4",
            "varied start faster than fixed, every size",
            len(faster) == len(sizes),
            f"at {len(faster)} of {len(sizes)} sizes; at {big}: "
            f"{_millions(work['varied'][big])} vs {_millions(work['fixed'][big])} moves{paper}",
            sizes_faster=len(faster),
            sizes=len(sizes),
        )
    ]
    higher = [s for s in sizes if coverage["varied"][s] >= coverage["fixed"][s]]
    worst = min(sizes, key=lambda s: coverage["varied"][s] - coverage["fixed"][s])
    out.append(
        _finding(
            "fig4-coverage-varied",
            "4",
            "coverage with varied start at least as high as fixed, every size",
            len(higher) == len(sizes),
            f"at {len(higher)} of {len(sizes)} sizes (mean %); closest at {worst}: "
            f"{coverage['varied'][worst]:.1f} vs {coverage['fixed'][worst]:.1f}",
            sizes_higher=len(higher),
            sizes=len(sizes),
        )
    )
    upper = [s for s in sizes if s >= COVERAGE_FROM_SIZE]
    if upper:
        low_start, low_size = min(
            ((start, s) for start in ("fixed", "varied") for s in upper),
            key=lambda p: coverage[p[0]][p[1]],
        )
        low = coverage[low_start][low_size]
        paper_low = [
            _paper_value("init", "coverage_pct", start, s)
            for start in ("fixed", "varied")
            for s in upper
        ]
        paper_text = f"; paper lowest {min(paper_low):.1f} %" if None not in paper_low else ""
        out.append(
            _finding(
                "fig4-coverage-99",
                "4",
                f"coverage about 99 % (mean >= {ABOUT_99_PCT:g}) from {COVERAGE_FROM_SIZE} up, "
                "both starts",
                low >= ABOUT_99_PCT,
                f"lowest {low:.1f} % ({low_start} start, size {low_size}){paper_text}",
                lowest_pct=low,
            )
        )
    return out


def paper_findings(records) -> dict:
    """The "reproduced?" block of `records` (tmaze's runs of the `heuristics` and `init`
    experiments; other records are ignored): `findings`, one dict per finding with `id`,
    `figure`, `claim`, `reproduced` (bool), `numbers` (the text of the numbers behind it) and its
    values; `protocol`, how each experiment's runs were made; `reproduced` and `of`, the count.
    Empty findings when there are no such runs."""
    groups = {
        exp: g
        for exp, g in report.group_records(records).items()
        if exp in ("heuristics", "init") and report.has_size_axis(g) and report.series(g, "moves")
    }
    found = []
    if "heuristics" in groups:
        found += _figure3(groups["heuristics"])
    found += _growth(groups)
    if "init" in groups:
        found += _figure4(groups["init"])
    return {
        "findings": found,
        "protocol": {exp: report.protocol_text(g) for exp, g in groups.items()},
        "reproduced": sum(f["reproduced"] for f in found),
        "of": len(found),
    }


def can_encode(stream, text: str) -> bool:
    """Whether `stream` can write `text` (a stream without an encoding takes any str)."""
    encoding = getattr(stream, "encoding", None)
    if not encoding:
        return True
    try:
        text.encode(encoding)
    except (UnicodeEncodeError, LookupError):
        return False
    return True


def render_findings(block, unicode: bool = True) -> str:
    """The "reproduced?" block as text: a heading with the protocol, one line per finding with
    its mark (a tick or a cross; "ok" / "NO" when not `unicode`) and its numbers, then the
    count. Empty when there are no findings."""
    found = block["findings"]
    if not found:
        return ""
    marks = MARKS if unicode else ASCII_MARKS
    protocols = block["protocol"]
    if len(set(protocols.values())) == 1:
        made = next(iter(protocols.values()))
    else:
        made = "; ".join(f"{exp}: {text}" for exp, text in protocols.items())
    lines = [f"reproduced? the paper's findings; work = median moves of a run ({made})"]
    for f in found:
        lines.append(f"  {marks[f['reproduced']]} Fig. {f['figure']}: {f['claim']}: {f['numbers']}")
    tail = ""
    if block["reproduced"] < block["of"]:
        tail = '; bench/README.md, "Where tmaze differs from the paper", explains each difference'
    lines.append(f"  {block['reproduced']} of {block['of']} reproduced{tail}")
    return "\n".join(lines) + "\n"
