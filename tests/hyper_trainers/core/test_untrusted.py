"""Untrusted YAML/JSON (config and study files, --set values, run folders' JSON, checkpoints):
refused in one line, in memory bounded by the input's size, never expanded."""

import json
import re
import tracemalloc

import pytest
import yaml

from hyper_trainers.cli import main
from hyper_trainers.core import untrusted
from hyper_trainers.core.typed_config import ConfigError, load_file, parse_override
from hyper_trainers.runs.checkpoint import CheckpointError, read_checkpoint
from hyper_trainers.study.config import load_study

#: nine levels of nine aliases each: 9**9 ≈ 3.9e8 leaves once expanded, 500 bytes as text
LAUGHS = "a: &a [lol, lol, lol, lol, lol, lol, lol, lol, lol]\n" + "".join(
    f"{b}: &{b} [{', '.join([f'*{a}'] * 9)}]\n" for a, b in zip("abcdefgh", "bcdefghi", strict=True)
)


def peak_bytes(call):
    """Run ``call`` and return (its exception or result, the peak bytes Python allocated)."""
    tracemalloc.start()
    try:
        try:
            outcome = call()
        except Exception as error:  # noqa: BLE001 - the test inspects it
            outcome = error
        return outcome, tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()


EXPANDED = "more than 1 000 000 YAML nodes once aliases are expanded"


def test_billion_laughs_config_file_is_refused_before_anything_expands(tmp_path, capsys):
    path = tmp_path / "laughs.yaml"
    # under a key the old loader's caller rejected as unknown, so the old code fails fast too
    path.write_text(LAUGHS + "generations: 1\n")
    error, peak = peak_bytes(lambda: load_file(path))
    assert isinstance(error, ConfigError)
    # level g (line 7) is the first whose expansion, 9**7 = 4.8e6 nodes, crosses the limit
    assert str(error) == f"config file '{path}': {EXPANDED} (at line 7)"
    assert peak < 2**20  # nothing was expanded (one expansion would need gigabytes)
    assert main(["--config", str(path), "--out", str(tmp_path / "run")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and EXPANDED in err[0]
    assert not (tmp_path / "run").exists()


def test_billion_laughs_study_file_is_refused(tmp_path):
    path = tmp_path / "laughs.yaml"
    path.write_text(LAUGHS)
    error, peak = peak_bytes(lambda: load_study(str(path)))
    assert isinstance(error, ConfigError) and EXPANDED in str(error)
    assert peak < 2**20


def test_aliases_within_the_bound_load_as_before(tmp_path):
    shared = {"episodes": 2, "kwargs": {"sensor_grid": [3, 5]}}
    path = tmp_path / "shared.yaml"
    path.write_text(yaml.safe_dump({"a": shared, "b": shared}))  # safe_dump writes &id001/*id001
    assert "*id001" in path.read_text()
    assert load_file(path) == {"a": shared, "b": shared}
    path.write_text("base: &b {episodes: 2}\nenv:\n  <<: *b\n  id: X\n")  # a merge key
    assert load_file(path)["env"] == {"episodes": 2, "id": "X"}


def test_the_node_count_includes_every_alias_expansion():
    nine = "a: &a [" + ", ".join(["1"] * 8) + "]\nb: [" + ", ".join(["*a"] * 10) + "]\n"
    # a: 9 nodes, b: 1 + 10 × 9, the two keys and the root mapping: 103
    assert untrusted.loads_yaml(nine, max_nodes=103)["b"][9] == [1] * 8
    with pytest.raises(untrusted.UntrustedInputError, match="more than 102 YAML nodes"):
        untrusted.loads_yaml(nine, max_nodes=102)


@pytest.mark.parametrize("suffix", [".yaml", ".json"])
def test_deep_nesting_is_refused_before_the_parser_recurses(tmp_path, suffix):
    path = tmp_path / f"deep{suffix}"
    depth = 100_000  # deeper than Python's recursion limit: the old loaders died in RecursionError
    path.write_text('{"a": ' + "[" * depth + "]" * depth + "}")
    error, peak = peak_bytes(lambda: load_file(path))
    assert isinstance(error, ConfigError)
    assert f"nesting deeper than {untrusted.MAX_DEPTH} levels" in str(error)
    assert peak < 8 * 2**20


def test_nesting_at_the_limit_is_read():
    depth = untrusted.MAX_DEPTH
    text = "[" * depth + "]" * depth
    assert untrusted.json_depth(text) == depth
    assert untrusted.loads_json(text) == untrusted.loads_yaml(text)
    with pytest.raises(untrusted.UntrustedInputError, match="deeper"):
        untrusted.loads_yaml("[" + text + "]")
    # brackets inside strings are text, not nesting
    assert untrusted.json_depth('{"k": "[[[[\\"[[[["}') == 1


def test_an_oversized_file_is_refused_reading_only_its_limit(tmp_path):
    path = tmp_path / "huge.yaml"
    with path.open("wb") as handle:
        handle.truncate(2**30)  # a sparse 1 GiB file: reading it whole would allocate 1 GiB
    error, peak = peak_bytes(lambda: load_file(path))
    assert isinstance(error, ConfigError)
    assert str(error) == f"config file '{path}' is larger than the limit of 8.0 MiB"
    assert peak < 2 * untrusted.MAX_CONFIG_BYTES  # the limit and one byte, not the file


def test_set_values_refuse_aliases_and_depth_and_keep_plain_text():
    with pytest.raises(ConfigError, match="--set env.kwargs: YAML alias '\\*a' is cyclic"):
        parse_override("env.kwargs=&a [1, *a]")
    with pytest.raises(ConfigError, match=f"--set env.kwargs: {EXPANDED}"):
        parse_override("env.kwargs=" + LAUGHS.replace("\n", ", ").join("{}"))
    with pytest.raises(ConfigError, match="--set env.kwargs: nesting deeper"):
        parse_override("env.kwargs=" + "[" * 1000 + "]" * 1000)
    with pytest.raises(ConfigError, match="larger than the limit"):
        parse_override("env.id=" + "x" * (untrusted.MAX_VALUE_BYTES + 1))
    assert parse_override("env.kwargs.sensor_grid=[2, 3]") == (
        ["env", "kwargs", "sensor_grid"],
        [2, 3],
    )
    assert parse_override("env.id=a: b: c")[1] == "a: b: c"  # not YAML: the text itself


def test_checkpoint_json_goes_through_the_bounded_loader(tmp_path):
    depth = 10_000
    (tmp_path / "checkpoint.json").write_text('{"format": ' + "[" * depth + "]" * depth + "}")
    with pytest.raises(CheckpointError, match="nesting deeper than"):
        read_checkpoint(tmp_path)


def test_resume_refuses_a_deep_config_json(tmp_path, capsys):
    (tmp_path / "config.json").write_text(
        json.dumps({"package": "vivae-hyper"})[:-1] + ', "x": ' + "[" * 5000 + "]" * 5000 + "}"
    )
    assert main(["--resume", str(tmp_path)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "nesting deeper than" in err[0]


@pytest.mark.parametrize(
    ("name", "text", "message"),
    [
        (
            "c.yaml",
            "generations: 3\nseed: 1\ngenerations: 5\n",
            "duplicate key 'generations' (line 3",
        ),
        ("c.yaml", "env:\n  id: CartPole-v1\n  id: Pendulum-v1\n", "duplicate key 'id' (line 3"),
        ("c.yaml", "env: {episodes: 1, episodes: 2}\n", "duplicate key 'episodes' (line 1"),
        (
            "c.json",
            '{"seed": 1,\n "env": {"id": "a"},\n "seed": 2}',
            "duplicate key 'seed' (line 3)",
        ),
        ("c.json", '{"env": {"id": "a",\n  "id": "b"}}', "duplicate key 'id' (line 2)"),
    ],
)
def test_a_key_given_twice_is_refused(tmp_path, capsys, name, text, message):
    path = tmp_path / name
    path.write_text(text)
    with pytest.raises(ConfigError, match=re.escape(message)):
        load_file(path)
    assert main(["--config", str(path), "--out", str(tmp_path / "run")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and str(path) in err[0] and message in err[0], err
    assert not (tmp_path / "run").exists()


def test_a_key_given_twice_in_a_set_value_is_refused():
    with pytest.raises(ConfigError, match="--set env.kwargs: duplicate key 'sensor_grid'"):
        parse_override("env.kwargs={sensor_grid: [3, 5], sensor_grid: [7, 15]}")


def test_same_keys_in_different_mappings_and_merge_keys_stay_allowed():
    text = "base: &b {a: 1, b: 2}\nc:\n  <<: *b\n  a: 3\nlist: [{a: 1}, {a: 2}]\n"
    assert untrusted.loads_yaml(text) == {
        "base": {"a": 1, "b": 2},
        "c": {"a": 3, "b": 2},
        "list": [{"a": 1}, {"a": 2}],
    }
    assert untrusted.loads_json('[{"a": 1}, {"a": {"a": 2}}]') == [{"a": 1}, {"a": {"a": 2}}]


def test_a_yaml_date_stays_the_text_it_was():
    # a datetime.date is no config value, and json.dumps (study.json, --set) fails on one
    assert untrusted.loads_yaml("name: 2024-05-01\nt: 2024-05-01 10:00:00\n") == {
        "name": "2024-05-01",
        "t": "2024-05-01 10:00:00",
    }
