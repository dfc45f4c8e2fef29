"""Untrusted YAML/JSON (config and study files, --set values, run folders' JSON, checkpoints):
refused in one line, in memory bounded by the input's size, never expanded."""

import json
import tracemalloc

import pytest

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


def test_billion_laughs_config_file_is_refused_at_its_first_anchor(tmp_path, capsys):
    path = tmp_path / "laughs.yaml"
    # under a key the old loader's caller rejected as unknown, so the old code fails fast too
    path.write_text(LAUGHS + "generations: 1\n")
    error, peak = peak_bytes(lambda: load_file(path))
    assert isinstance(error, ConfigError)
    assert "anchors and aliases are not allowed ('a' at line 1)" in str(error)
    assert peak < 2**20  # nothing was expanded (one expansion would need gigabytes)
    assert main(["--config", str(path), "--out", str(tmp_path / "run")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "anchors and aliases are not allowed" in err[0]
    assert not (tmp_path / "run").exists()


def test_billion_laughs_study_file_is_refused(tmp_path):
    path = tmp_path / "laughs.yaml"
    path.write_text(LAUGHS)
    error, peak = peak_bytes(lambda: load_study(str(path)))
    assert isinstance(error, ConfigError) and "aliases are not allowed" in str(error)
    assert peak < 2**20


def test_merge_keys_need_an_alias_and_are_refused(tmp_path):
    path = tmp_path / "merge.yaml"
    path.write_text("base: &b {episodes: 2}\nenv:\n  <<: *b\n")
    with pytest.raises(ConfigError, match="aliases are not allowed"):
        load_file(path)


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
    with pytest.raises(ConfigError, match="--set env.kwargs: YAML anchors and aliases"):
        parse_override("env.kwargs=&a [1, *a]")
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
