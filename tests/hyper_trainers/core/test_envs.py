import pytest

from hyper_trainers.core.envs import (
    EnvError,
    make_env,
    resolve_spec,
    resolve_vectorization,
)


def test_module_prefixed_ids_import_their_module():
    assert resolve_spec("slow_env:SlowSine-v0").id == "SlowSine-v0"
    assert resolve_spec("gymnasium.envs.classic_control:CartPole-v1").id == "CartPole-v1"


def test_unknown_ids_and_modules_are_one_line_errors():
    with pytest.raises(EnvError, match="unknown env 'NoSuchEnv-v0'") as info:
        resolve_spec("NoSuchEnv-v0")
    assert "\n" not in str(info.value)
    with pytest.raises(EnvError, match="cannot import module 'no_such_module'"):
        resolve_spec("no_such_module:Foo-v0")
    with pytest.raises(EnvError, match="cannot create env"):
        make_env("CartPole-v1", {"no_such_kwarg": 1})


def test_vectorization_resolution():
    # CartPole's native env draws every copy from one generator: results would depend on the
    # batch size, so auto falls back to sync; forcing native is allowed.
    assert resolve_vectorization("CartPole-v1", None, "auto") == "sync"
    assert resolve_vectorization("CartPole-v1", None, "native") == "native"
    assert resolve_vectorization("Pendulum-v1", None, "auto") == "sync"
    with pytest.raises(EnvError, match="no native vector mode"):
        resolve_vectorization("Pendulum-v1", None, "native")
