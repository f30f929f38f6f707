"""Fuzz tests for sweep specs: whatever a spec holds, TOML or JSON, `tmaze batch` either
expands it into jobs or refuses it with one line naming the file (and the key); never a traceback,
never a hang, and nothing written for a refused spec. Plus "did you mean" for mistyped keys."""

import json
import shutil
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from tmaze import batch
from tmaze.core.errors import TmazeError

MAZE7 = Path(__file__).resolve().parent / "data" / "maze7x7.txt"

KEYS = ["name", "output", "repeats", "seeds", "timeout_s", "mazes", "config", "bogus"]
CONFIG_KEYS = [
    "episodes",
    "max_moves",
    "gamma",
    "heuristic",
    "start",
    "agents",
    "threads",
    "alpha",
    "preset",
    "seed",
    "reward",
    "until",
    "epsiodes",
]
scalars = st.one_of(
    st.none(),
    st.booleans(),
    st.integers(-3, 10**20),
    st.floats(allow_nan=True, allow_infinity=True),
    st.sampled_from(["", "default", "deadend", "varied", "table1", "m.txt", "5:9"]),
)
values = st.recursive(
    scalars,
    lambda inner: (
        st.lists(inner, max_size=3)
        | st.dictionaries(
            st.sampled_from(["files", "generate", "sizes", "kind", "seed", "braid", "x"]),
            inner,
            max_size=3,
        )
    ),
    max_leaves=8,
)
mazes = st.fixed_dictionaries(
    {},
    optional={
        "files": st.one_of(st.just(["m.txt"]), st.just("m.txt"), st.just(["*.txt"]), values),
        "generate": st.one_of(
            st.fixed_dictionaries(
                {"sizes": st.sampled_from(["5:9:2", "7", [5, 7], "9:5", 4, "x"])},
                optional={
                    "kind": st.sampled_from(["paper", "perfect", "x"]),
                    "seed": values,
                    "braid": values,
                },
            ),
            values,
        ),
    },
)
configs = st.dictionaries(st.sampled_from(CONFIG_KEYS), values, max_size=4).map(
    lambda d: {"episodes": 20, "max_moves": 100, **d}
)
specs = st.fixed_dictionaries(
    {"mazes": mazes, "config": configs},
    optional={k: values for k in KEYS if k not in ("mazes", "config")},
)


def _check(tmp_path, path):
    try:
        spec = batch.load_spec(path)
    except TmazeError as e:
        message = str(e)
        assert "\n" not in message and str(path) in message
        assert not (tmp_path / "sweep.jsonl").exists()
        return
    assert spec.jobs and all(len(j.job_id) == 16 for j in spec.jobs)
    assert len({j.job_id for j in spec.jobs}) == len(spec.jobs)


@pytest.mark.slow
@settings(
    max_examples=150,
    deadline=None,
    suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow],
)
@given(data=specs)
def test_fuzz_json_specs_expand_or_are_refused_with_one_line(tmp_path, data):
    shutil.copy(MAZE7, tmp_path / "m.txt")
    path = tmp_path / "sweep.json"
    path.write_text(json.dumps(data))
    _check(tmp_path, path)


experiment_specs = st.fixed_dictionaries(
    {
        "experiment": st.one_of(st.sampled_from(["heuristics", "init", "all", "scale"]), values),
        "sizes": st.one_of(st.sampled_from(["5:9:2", "7", [5, 7], "9:5", 4, "x", []]), values),
        "repeats": st.one_of(st.integers(0, 2), values),
    },
    optional={
        "seed": values,
        "kind": values,
        "same_maze": values,
        "maze_folder": st.one_of(st.just("."), values),
        "config": st.dictionaries(st.sampled_from(CONFIG_KEYS), values, max_size=3),
        "name": values,
        "timeout_s": values,
    },
).map(lambda d: {**d, "config": {"episodes": 20, "max_moves": 100, **d.get("config", {})}})


@settings(
    max_examples=100,
    deadline=None,
    suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow],
)
@given(data=experiment_specs)
def test_fuzz_experiment_specs_expand_or_are_refused_with_one_line(tmp_path, data):
    shutil.copy(MAZE7, tmp_path / "m.txt")
    path = tmp_path / "sweep.json"
    path.write_text(json.dumps(data))
    _check(tmp_path, path)


@settings(
    max_examples=150, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(text=st.text(alphabet="[]{}=\"'#.,:=-_ \n\t\x00abcdefmnoprstuxyz0123456789", max_size=80))
def test_fuzz_toml_text_is_parsed_or_refused_with_one_line(tmp_path, text):
    shutil.copy(MAZE7, tmp_path / "m.txt")
    path = tmp_path / "sweep.toml"
    path.write_text('[mazes]\nfiles = ["m.txt"]\n' + text)
    _check(tmp_path, path)


@pytest.mark.parametrize(
    "text, hint",
    [
        ('[mazes]\nfiles = ["m.txt"]\n[config]\nepsiodes = 3\n', "did you mean 'episodes'"),
        ('repaets = 2\n[mazes]\nfiles = ["m.txt"]\n', "did you mean 'repeats'"),
        ('[mazes]\nfiels = ["m.txt"]\n', "did you mean 'files'"),
        ('[mazes]\nfiles = ["m.txt"]\n[config]\nheuristic = "deadned"\n', "did you mean 'deadend'"),
    ],
)
def test_a_mistyped_key_or_value_suggests_the_closest_name(tmp_path, text, hint):
    shutil.copy(MAZE7, tmp_path / "m.txt")
    path = tmp_path / "sweep.toml"
    path.write_text(text)
    with pytest.raises(TmazeError, match=hint):
        batch.load_spec(path)
