import math

import numpy as np
import pytest
from gp_strategies import SCALAR, clamp
from hypothesis import given
from hypothesis import strategies as st

from hyper_trainers.gp import FUNCTIONS, LIMIT, Function, sanitize
from hyper_trainers.gp.functions import get_function

finite = st.floats(allow_nan=False, allow_infinity=False)


def test_the_paper_function_set():
    # eq. (1): x+y, x·y, sin x, cos x, atan x, sqrt|x|, |x|, e^(-x²), e^(-(x-y)²)
    assert set(FUNCTIONS) == set("add mul sin cos atan sqrt_abs abs gauss gauss2".split())
    assert {n for n, f in FUNCTIONS.items() if f.arity == 2} == {"add", "mul", "gauss2"}


@pytest.mark.parametrize("name", sorted(FUNCTIONS))
def test_matches_scalar_reference(name):
    f = FUNCTIONS[name]
    rng = np.random.default_rng(0)
    args = [rng.uniform(-6, 6, 50) for _ in range(f.arity)]
    expected = [clamp(SCALAR[name](*(a[i] for a in args))) for i in range(50)]
    np.testing.assert_allclose(f(*args), expected, rtol=1e-13, atol=1e-15)


@pytest.mark.parametrize("name", sorted(FUNCTIONS))
@given(data=st.data())
def test_finite_and_bounded_for_any_inputs(name, data):
    f = FUNCTIONS[name]
    args = [np.array(data.draw(st.lists(finite, min_size=1, max_size=4).map(sorted)))]
    args = [np.resize(args[0], 4) for _ in range(f.arity)]
    args = [sanitize(a.copy()) for a in args]  # what a tree hands a function
    out = f(*args)
    assert np.all(np.isfinite(out)) and np.all(np.abs(out) <= LIMIT)


def test_sanitize_maps_nan_and_inf():
    out = sanitize(np.array([np.nan, np.inf, -np.inf, 1e300, -2.0]))
    np.testing.assert_array_equal(out, [0.0, LIMIT, -LIMIT, LIMIT, -2.0])


def test_a_misbehaving_user_function_is_contained():
    div = Function("div", 2, np.divide)
    out = div(np.array([1.0, 0.0, -1.0]), np.zeros(3))
    np.testing.assert_array_equal(out, [LIMIT, 0.0, -LIMIT])


def test_unknown_function_names_the_choices():
    with pytest.raises(ValueError, match="unknown GP function 'tan'.*gauss2"):
        get_function("tan")


def test_bad_arity_rejected():
    with pytest.raises(ValueError, match="arity"):
        Function("bad", 0, np.add)


def test_gauss_values():
    assert FUNCTIONS["gauss"](np.array([0.0]))[0] == 1.0
    assert math.isclose(FUNCTIONS["gauss2"](np.array([2.0]), np.array([1.0]))[0], math.exp(-1))
