"""The report's measurements spread over processes: in order, errors raised, workers checked."""

from __future__ import annotations

import os

import pytest

from hyper_trainers.study.parallel import map_in_order


def square_and_pid(x: int) -> tuple[int, int]:
    return x * x, os.getpid()


def fail_on_three(x: int) -> int:
    if x == 3:
        raise ValueError("three is not allowed")
    return x


def test_results_come_in_the_order_of_the_items_from_other_processes():
    results = map_in_order(square_and_pid, range(6), workers=2)
    assert [r for r, _ in results] == [0, 1, 4, 9, 16, 25]
    assert os.getpid() not in {pid for _, pid in results}


def test_one_worker_measures_here():
    results = map_in_order(square_and_pid, [2, 3], workers=1)
    assert results == [(4, os.getpid()), (9, os.getpid())]


def test_a_measurement_s_error_is_raised_with_its_message():
    with pytest.raises(ValueError, match="three is not allowed"):
        map_in_order(fail_on_three, range(5), workers=2)


def test_workers_must_be_positive():
    with pytest.raises(ValueError, match="workers must be at least 1, got 0"):
        map_in_order(fail_on_three, [1], workers=0)
