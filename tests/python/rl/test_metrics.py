"""Metrics on hand-built paths whose answers are known in closed form."""

import math

import numpy as np
import pytest

from supsafe.rl import metrics


def circle(radius, n, turns=1.0):
    a = np.linspace(0.0, 2 * math.pi * turns, n, endpoint=False)
    return np.stack([radius * np.cos(a), radius * np.sin(a)], axis=1)


def test_distance_of_a_straight_line():
    p = np.stack([np.linspace(0, 10, 101), np.zeros(101)], axis=1)
    assert metrics.path_distance(p) == pytest.approx(10.0)


def test_straight_line_has_no_curvature():
    p = np.stack([np.linspace(0, 10, 101), 0.5 * np.linspace(0, 10, 101)], axis=1)
    assert metrics.total_curvature(p) == pytest.approx(0.0, abs=1e-9)


def test_curvature_of_a_circle_is_one_over_radius():
    k = metrics.curvatures(circle(4.0, 2000))
    assert np.allclose(np.abs(k), 0.25, rtol=1e-3)
    # Σ|κ| over N points of a circle = N/R approximately (each κ ≈ 1/R)
    assert metrics.total_curvature(circle(4.0, 2000)) == pytest.approx(1998 / 4.0, rel=1e-3)


def test_curvature_sign_follows_turn_direction():
    assert np.all(metrics.curvatures(circle(2.0, 100)) > 0)  # counter-clockwise
    assert np.all(metrics.curvatures(circle(2.0, 100)[::-1]) < 0)


def test_zigzag_costs_more_curvature_than_a_smooth_path():
    x = np.linspace(0, 10, 51)
    smooth = np.stack([x, np.zeros_like(x)], axis=1)
    zigzag = np.stack([x, 0.05 * (-1) ** np.arange(51)], axis=1)
    assert metrics.total_curvature(zigzag) > 10 * (metrics.total_curvature(smooth) + 1e-9)
    assert metrics.path_distance(zigzag) > metrics.path_distance(smooth)


def test_stopped_points_are_ignored_for_curvature():
    p = np.array([[0, 0], [1, 0], [1, 0], [1, 0], [2, 0]], dtype=float)
    assert metrics.total_curvature(p) == pytest.approx(0.0)


def test_mean_abs_steering():
    assert metrics.mean_abs_steering([0.1, -0.3, 0.2]) == pytest.approx(0.2)
    assert metrics.mean_abs_steering([]) == 0.0


def test_success_rate_and_errors():
    assert metrics.success_rate(19, 20) == pytest.approx(0.95)
    with pytest.raises(ValueError):
        metrics.success_rate(0, 0)
    with pytest.raises(ValueError):
        metrics.success_rate(21, 20)


def test_normalised_lap_time():
    assert metrics.normalised_lap_time(86.6, "MCO") == pytest.approx(1.0)
    with pytest.raises(ValueError, match="known"):
        metrics.normalised_lap_time(10.0, "monza")


def test_bad_paths_are_rejected():
    with pytest.raises(ValueError):
        metrics.path_distance(np.zeros(5))
    with pytest.raises(ValueError):
        metrics.total_curvature([[0, 0], [np.nan, 1], [2, 2]])
