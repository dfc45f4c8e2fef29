from dataclasses import dataclass, field
from typing import Literal

import pytest

from hyper_trainers.core.typed_config import (
    ConfigError,
    from_dict,
    load_file,
    merge,
    nest,
    parse_override,
    to_dict,
)


@dataclass(frozen=True)
class Inner:
    size: int = 3
    ratio: float = 0.5


@dataclass(frozen=True)
class Outer:
    name: str = "x"
    mode: Literal["a", "b"] = "a"
    limit: int | None = None
    grid: tuple[int, int] = (3, 5)
    inner: Inner = field(default_factory=Inner)


def test_defaults_nesting_and_coercion():
    c = from_dict(Outer, {"inner": {"ratio": 1}, "grid": [2, 4], "limit": None})
    assert c == Outer(inner=Inner(ratio=1.0), grid=(2, 4))
    assert isinstance(c.inner.ratio, float)
    assert from_dict(Outer, to_dict(c)) == c


@pytest.mark.parametrize(
    "data, message",
    [
        ({"nmae": "y"}, "unknown key 'nmae'; allowed keys: grid, inner, limit, mode, name"),
        ({"inner": {"sise": 1}}, "unknown key 'inner.sise'; allowed keys: ratio, size"),
        ({"inner": {"size": "3"}}, "inner.size: expected an integer, got '3'"),
        ({"inner": {"size": True}}, "inner.size: expected an integer"),
        ({"mode": "c"}, "mode: invalid value 'c'; choose one of a, b"),
        ({"limit": 1.5}, "limit: expected an integer"),
        ({"grid": [1]}, "grid: expected 2 values"),
        ({"inner": 3}, "inner: expected a mapping"),
    ],
)
def test_errors_name_the_key(data, message):
    with pytest.raises(ConfigError) as info:
        from_dict(Outer, data)
    assert message in str(info.value)
    assert "\n" not in str(info.value)


def test_files(tmp_path):
    (tmp_path / "a.yaml").write_text("name: y\ninner:\n  size: 4\n")
    (tmp_path / "a.json").write_text('{"name": "z"}')
    (tmp_path / "bad.yaml").write_text("name: [unclosed\n")
    (tmp_path / "list.yaml").write_text("- 1\n")
    assert load_file(tmp_path / "a.yaml") == {"name": "y", "inner": {"size": 4}}
    assert load_file(tmp_path / "a.json") == {"name": "z"}
    with pytest.raises(ConfigError, match="cannot parse config file"):
        load_file(tmp_path / "bad.yaml")
    with pytest.raises(ConfigError, match="mapping at the top level"):
        load_file(tmp_path / "list.yaml")
    with pytest.raises(ConfigError, match="cannot read config file"):
        load_file(tmp_path / "missing.yaml")


def test_overrides():
    assert parse_override("a.b=3") == (["a", "b"], 3)
    assert parse_override("x=null") == (["x"], None)
    assert parse_override("x=[3, 5]") == (["x"], [3, 5])
    assert parse_override("x=hello") == (["x"], "hello")
    for bad in ("novalue", "=3", "a..b=1"):
        with pytest.raises(ConfigError, match="KEY=VALUE"):
            parse_override(bad)
    assert merge({"a": {"b": 1, "c": 2}}, nest(["a", "b"], 5)) == {"a": {"b": 5, "c": 2}}
