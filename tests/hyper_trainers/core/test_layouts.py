import numpy as np
import pytest

from hyper_trainers.core import layouts


def test_line_spans_and_centres():
    np.testing.assert_allclose(layouts.line(3, y=-1.0), [[-1, -1], [0, -1], [1, -1]])
    np.testing.assert_allclose(layouts.line(1, y=0.5), [[0.0, 0.5]])


def test_cartesian_grid_is_row_major():
    g = layouts.cartesian_grid(2, 3)
    assert g.shape == (6, 2)
    np.testing.assert_allclose(g[:3, 1], -1.0)  # first row
    np.testing.assert_allclose(g[:3, 0], [-1, 0, 1])
    np.testing.assert_allclose(g[3:, 1], 1.0)


def test_polar_grid_ring_major_and_to_cartesian():
    p = layouts.polar_grid([10, 20], [-np.pi / 2, 0, np.pi / 2])
    assert p.shape == (6, 2)
    np.testing.assert_allclose(p[:3, 0], 10)
    xy = layouts.polar_to_cartesian(p)
    np.testing.assert_allclose(xy[0], [-10, 0], atol=1e-12)  # left
    np.testing.assert_allclose(xy[1], [0, 10], atol=1e-12)  # ahead
    np.testing.assert_allclose(xy[5], [20, 0], atol=1e-12)  # right


def test_empty_layout_is_an_error():
    with pytest.raises(ValueError, match="at least one node"):
        layouts.line(0)
