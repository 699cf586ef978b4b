"""The circle primitives: the fast H equals the plain Algorithm 1; LS and F behave as eqs. 19-27 say."""

import math

import numpy as np
import pytest
from dummyarm.errors import DummyarmError
from dummyarm.estimate.circle import (
    Circle,
    centre_from_point,
    hough_circle,
    ls_circle,
    path_normals,
)
from dummyarm.estimate.kernel import hough_circle_kernel

from tests.support.reference_ht import hough_reference, hough_reference_s


def _arc(rng, n, centre, radius, a0, a1, noise_mm, normal_noise_rad):
    a = np.linspace(a0, a1, n)
    pts = centre + radius * np.column_stack((np.cos(a), np.sin(a))) + rng.normal(0, noise_mm, (n, 2))
    b = a + rng.normal(0, normal_noise_rad, n)
    return pts, np.column_stack((np.cos(b), np.sin(b)))


@pytest.mark.parametrize("seed", range(6))
def test_fast_hough_equals_reference_algorithm_1(seed):
    rng = np.random.default_rng(seed)
    n = int(rng.integers(20, 120))
    centre = rng.uniform(-2000, 2000, 2)
    radius = rng.uniform(80, 480)
    a0 = rng.uniform(-np.pi, np.pi)
    pts, nor = _arc(
        rng, n, centre, radius, a0, a0 + rng.uniform(0.3, 2.0), rng.uniform(0, 2), rng.uniform(0, 0.02)
    )
    if seed % 3 == 0:  # add clutter: votes that agree on nothing
        pts[: n // 5] += rng.uniform(-300, 300, (n // 5, 2))
    fast = hough_circle(pts, nor)
    assert (fast.r_mm, fast.s_mm, fast.t_mm, fast.support) == hough_reference(pts, nor)


def test_fast_hough_breaks_ties_like_the_reference():
    # three points far apart whose normal lines never meet: every cell has one vote, so the
    # winner is decided by the tie rule alone (the smallest r, then s, then t)
    pts = np.array([[0.3, 0.2], [700.0, -900.0], [-1500.0, 40.0]])
    nor = np.array([[1.0, 0.0], [0.0, 1.0], [0.6, 0.8]])
    fast = hough_circle(pts, nor)
    assert (fast.r_mm, fast.s_mm, fast.t_mm, fast.support) == hough_reference(pts, nor)


def test_hough_recovers_a_noiseless_circle_even_near_vertical_normals():
    rng = np.random.default_rng(1)
    pts, nor = _arc(rng, 60, np.array([10.0, -20.0]), 200.0, np.deg2rad(60), np.deg2rad(90), 0.0, 0.0)
    c = hough_circle(pts, nor)
    assert (c.r_mm, c.s_mm, c.t_mm) == (200.0, 10.0, -20.0)
    assert c.support == 60


def test_eq18_s_parametrisation_degenerates_near_vertical_and_ours_does_not():
    # the arc where the identification path ends: the forearm within 10 deg of vertical
    rng = np.random.default_rng(2)
    psi = np.deg2rad(np.linspace(80, 89.5, 40))
    pts = np.array([5.0, 3.0]) + 200.0 * np.column_stack((np.cos(psi), np.sin(psi)))
    pts += rng.normal(0, 0.2, pts.shape)
    r_s, _, _, votes_s = hough_reference_s(pts, psi)
    ours = hough_circle(pts, np.column_stack((np.cos(psi), np.sin(psi))))
    assert abs(ours.r_mm - 200) <= 1 and ours.support >= 20
    # with s steps of 1 mm the line crosses ~tan(psi) mm of t per step: cells near the centre are skipped
    assert votes_s < ours.support / 2 or abs(r_s - 200) > 5


def test_ls_is_exact_on_a_circle_and_rejects_a_line():
    a = np.linspace(0.2, 1.0, 50)
    pts = np.array([-300.0, 40.0]) + 250.0 * np.column_stack((np.cos(a), np.sin(a)))
    c = ls_circle(pts)
    assert c.r_mm == pytest.approx(250.0, abs=1e-8)
    assert (c.s_mm, c.t_mm) == pytest.approx((-300.0, 40.0), abs=1e-8)
    with pytest.raises(DummyarmError, match="collinear"):
        ls_circle(np.column_stack((np.arange(10.0), 2 * np.arange(10.0))))


def test_f_uses_atan2_in_every_quadrant():
    # eq. 19's arctan(|dz| / |dx|) would fold all four into [0, pi/2]
    for psi in (0.3, 2.0, -2.5, -0.7):
        n = np.array([[math.cos(psi), math.sin(psi)]])
        centre, psi_c = centre_from_point(np.array([[100.0, 50.0]]), n, 30.0)
        assert psi_c[0] == pytest.approx(psi)
        assert centre[0] == pytest.approx([100 - 30 * math.cos(psi), 50 - 30 * math.sin(psi)])


@pytest.mark.parametrize("direction", [1.0, -1.0])
def test_chord_normals_are_exact_on_a_circle_up_to_its_ends_whichever_way_the_path_runs(direction):
    # the bias: a fitted derivative shrank the arc's span by ~2 deg at its ends; chords do not
    a = np.linspace(0.0, 0.6, 150)[:: int(direction)]
    centre = np.array([-500.0, 0.0])
    pts = centre + 300.0 * np.column_stack((np.cos(a), np.sin(a)))
    normals, has = path_normals(pts, half=5)
    assert has.sum() == 140 and not has[:5].any() and not has[-5:].any()
    expected = np.column_stack((np.cos(a), np.sin(a)))
    assert np.max(np.abs(normals[has] - expected[has])) < 1e-12


def test_kernel_vote_finds_a_short_noisy_arc_where_hard_votes_tie_to_the_smallest_radius():
    rng = np.random.default_rng(3)
    a = np.deg2rad(np.linspace(-10, 15, 90))  # a 25 deg elbow arc, 2 mm apart
    centre = np.array([-487.6, 84.8])
    pts = centre + 315.0 * np.column_stack((np.cos(a), np.sin(a))) + rng.normal(0, 0.2, (90, 2))
    start = Circle(305.0, -478.0, 84.0, 0.0)  # a first circle 10 mm off along the arc's axis
    c = hough_circle_kernel(pts, start, width_mm=1.0)
    assert abs(c.r_mm - 315.0) < 3.0 and np.hypot(c.s_mm - centre[0], c.t_mm - centre[1]) < 3.0
    # far outliers cast no vote
    dirty = np.concatenate((pts, pts[:9] + rng.uniform(30, 80, (9, 2))))
    d = hough_circle_kernel(dirty, start, width_mm=1.0)
    assert abs(d.r_mm - c.r_mm) < 1.5


def test_fast_hough_equals_reference_on_a_long_path_with_more_buckets():
    # 420 points vote 210000 times: the hash grows past its minimum of 2**14 buckets
    rng = np.random.default_rng(42)
    pts, nor = _arc(rng, 420, np.array([-480.0, 90.0]), 301.0, 0.0, 0.5, 0.7, 0.01)
    fast = hough_circle(pts, nor)
    assert (fast.r_mm, fast.s_mm, fast.t_mm, fast.support) == hough_reference(pts, nor)


@pytest.mark.parametrize("case", ["arc", "dwell", "clutter", "whole turn"])
def test_fast_hough_that_votes_only_the_radii_that_may_win_equals_reference(case):
    # enough points for the slabs' bounds (PRUNE_MIN_POINTS): the radii left out must hold no winner
    rng = np.random.default_rng(11)
    span = 2 * np.pi if case == "whole turn" else 1.2
    pts, nor = _arc(rng, 160, np.array([-200.0, 35.0]), 190.0, 0.1, 0.1 + span, 0.5, 0.004)
    if case == "dwell":  # a third of the samples at one place: their votes stack at every radius
        pts[:50], nor[:50] = pts[0], nor[0]
    if case == "clutter":
        pts[:40] += rng.uniform(-300, 300, (40, 2))
    fast = hough_circle(pts, nor)
    assert (fast.r_mm, fast.s_mm, fast.t_mm, fast.support) == hough_reference(pts, nor)


@pytest.mark.parametrize("case", ["dwell", "whole circle"])
def test_the_slab_bound_is_above_every_cells_votes_at_its_radii(case):
    from dummyarm.estimate.circle import SLAB_HALF, _slab_bounds

    rng = np.random.default_rng(5)
    if case == "dwell":
        pts, nor = _arc(rng, 150, np.array([30.0, -60.0]), 120.0, -0.4, 0.9, 0.6, 0.01)
        pts[:30] = pts[0]  # whose votes stack in one cell whatever the radius
        nor[:30] = nor[0]
    else:
        # noiseless, every normal through the centre, at a radius as far from its slab's middle as
        # any: there the votes spread over the whole square the bound allows for
        a = np.linspace(0.0, 2 * np.pi, 150, endpoint=False)
        nor = np.column_stack((np.cos(a), np.sin(a)))
        pts = np.array([30.25, -60.25]) + (3 * (2 * SLAB_HALF + 1) + 1) * nor
    one = 1 << 16
    p = np.rint(pts * one).astype(np.int64) + one // 2
    u = np.rint(nor * one).astype(np.int64)
    rho = 120
    mid, bound = _slab_bounds(p, u, rho)
    for r in range(1, rho + 1):  # the exact accumulator, radius by radius
        _, most = np.unique((p - r * u) >> 16, axis=0, return_counts=True)
        slab = (r - 1) // (2 * SLAB_HALF + 1)
        assert abs(mid[slab] - r) <= SLAB_HALF and most.max() <= bound[slab]
    assert bound.max() > 2 * bound.min()  # and one that prunes: most radii cannot hold the circle


def _kernel_vote_in_full(pts, around, width_mm, half=30):
    """The kernel vote as it was written first: every cell of each window voted in float64, no screen."""
    from dummyarm.estimate.kernel import _kernel_votes

    i, j = round(around.s_mm), round(around.t_mm)
    for _ in range(5):
        ss, tt = np.meshgrid(
            np.arange(i - half, i + half + 1), np.arange(j - half, j + half + 1), indexing="ij"
        )
        s, t = ss.ravel().astype(float), tt.ravel().astype(float)
        r, score = _kernel_votes(pts, s, t, 2.0 * width_mm**2)
        score[(r < 1.0) | (r > 500.0)] = -1.0
        c = int(np.argmax(score))
        best = Circle(float(r[c]), s[c], t[c], float(score[c]))
        if max(abs(s[c] - i), abs(t[c] - j)) < half:
            break
        i, j = int(s[c]), int(t[c])
    return best


@pytest.mark.parametrize("seed", range(8))
def test_the_float32_screen_leaves_the_kernel_vote_as_the_full_float64_vote(seed):
    rng = np.random.default_rng(seed)
    span = np.deg2rad(rng.uniform(8.0, 40.0))
    a = np.linspace(-span / 2, span / 2, int(rng.integers(25, 120)))
    centre = np.array([-480.0, 85.0]) + rng.uniform(-5.0, 5.0, 2)
    radius = rng.uniform(260.0, 340.0)
    noise = rng.normal(0, rng.uniform(0.1, 1.5), (a.size, 2))
    pts = centre + radius * np.column_stack((np.cos(a), np.sin(a))) + noise
    start = Circle(radius - 20.0, round(centre[0]) + 25.0, round(centre[1]) - 2.0, 0.0)  # a first circle off
    width = float(rng.uniform(1.0, 3.0))
    # the same cell, radius and score, bit for bit, window walks included
    assert hough_circle_kernel(pts, start, width_mm=width) == _kernel_vote_in_full(pts, start, width)


@pytest.mark.parametrize("seed", range(4))
def test_the_block_bound_is_above_every_cells_score_in_the_block(seed):
    from dummyarm.estimate.kernel import _block_bounds, _kernel_votes

    rng = np.random.default_rng(seed)
    a = np.linspace(-0.2, 0.25, int(rng.integers(15, 80)))
    centre = np.array([-480.0, 85.0])
    pts = centre + 300.0 * np.column_stack((np.cos(a), np.sin(a))) + rng.normal(0, 0.5, (a.size, 2))
    pts[:3] += rng.uniform(20.0, 60.0, (3, 2))  # outliers, which a bound must not forget
    width = float(rng.uniform(1.0, 3.0))
    s0 = np.round(centre[0] + rng.uniform(-30.0, 30.0, 40))
    t0 = np.round(centre[1] + rng.uniform(-30.0, 30.0, 40))
    half = 4  # blocks of 9 x 9 cells: their sides see the arc from other directions than the centre
    bound = _block_bounds(pts, s0, t0, float(half), width)
    e = np.arange(-half, half + 1)
    ds, dt = (v.ravel() for v in np.meshgrid(e, e, indexing="ij"))
    _, score = _kernel_votes(pts, (s0[:, None] + ds).ravel(), (t0[:, None] + dt).ravel(), 2.0 * width**2)
    best = score.reshape(s0.size, -1).max(axis=1)
    assert np.all(bound >= best)
    assert np.mean(bound < 0.9 * pts.shape[0]) > 0.2  # and one that prunes: far blocks score low


def test_a_window_smaller_than_a_block_is_voted_in_full():
    rng = np.random.default_rng(7)
    a = np.linspace(-0.15, 0.2, 60)
    pts = np.array([-480.0, 85.0]) + 300.0 * np.column_stack((np.cos(a), np.sin(a)))
    pts += rng.normal(0, 0.3, pts.shape)
    start = Circle(298.0, -479.0, 86.0, 0.0)
    for half in (1, 2):  # 3 x 3 and 5 x 5 windows: no block centre in some of them
        got = hough_circle_kernel(pts, start, width_mm=1.5, half_mm=float(half))
        assert got == _kernel_vote_in_full(pts, start, 1.5, half=half)
