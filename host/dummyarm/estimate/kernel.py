"""The elbow circle's refining vote: eq. 13 voted without eq. 18's normals, each vote spread in r.

Algorithm 1 with chord normals gives a first circle on the elbow path; with normals a degree or
two off, 1 mm cells rarely gather more than a handful of votes, so the circle is refined here by
a kernel vote over a window of centre cells about it (docs/method.md, "Ambiguities" and "The fast
Hough transform"). The costliest step of Upsilon_HT, so it is done in three passes: an upper
bound on the score of every block of BLOCK x BLOCK cells (`_block_bounds`) leaves out the blocks
that cannot beat a score already voted, a float32 screen picks among the rest the cells that may
win, and only those are voted in float64, which decides.
"""

from __future__ import annotations

import functools

import numpy as np

from dummyarm.estimate.circle import HOUGH_BIN_MM, RHO_MM, Circle, check_points, scratch

BLOCK = 5  # cells a side of the blocks whose scores are bounded at once (3 prunes more, 5 costs less)
SEED_BLOCKS = 4  # the best-bounded blocks whose centres are voted first: their best score prunes the rest
# the bound's steps, in kernel widths: a vote within tau_j of r is at most exp(-tau_{j-1}^2 / 2 w^2)
BOUND_STEPS = np.array([0.25, 0.5, 0.75, 1.0, 1.25, 1.5, 2.0, 2.5, 3.0, 4.0, 5.0, 6.5])
COUNT_TESTS = (0, 1, 2, 3, 4, 6, 8, 11, 15, 20)  # the counts tried: every point but these many
BOUND_SLACK_MM = 1e-6  # the bound's distances are float64 as the vote's, but summed in another order


def hough_circle_kernel(
    xz_mm: np.ndarray,
    around: Circle,
    width_mm: float,
    half_mm: float = 30.0,
    rho_mm: float = RHO_MM,
    bin_mm: float = HOUGH_BIN_MM,
) -> Circle:
    """Eq. 13 voted without eq. 18's normals, each vote spread by a Gaussian of `width_mm` in r.

    For every centre cell (s, t) of the grid (`bin_mm`) in a window of +-half_mm about a first circle,
    each point votes exp(-(|x_i - c| - r)^2 / 2 w^2) for the radius r, and r is where that
    cell's votes peak (three mean-shift steps from the median distance). The best cell wins; a
    winner on the window's edge moves the window there (at most 4 times). Hard 1 mm votes are
    degenerate on a short arc (every centre along the arc's axis gathers all the votes within one
    radius bin, and the tie rule then picks the smallest radius); spread votes are not. With
    votes spread this is a redescending M-estimate of the circle: an outlier far from the circle
    casts no vote.
    """
    xz = check_points(xz_mm, "Hough transform")
    b = float(bin_mm)
    half = round(half_mm / b)
    moves = 4
    # every cell a walk of `moves` window shifts can reach (each shift moves the window's centre at
    # most `half`), scored at most once: the windows overlap
    reach = half * (moves + 1)
    i0, j0 = round(around.s_mm / b), round(around.t_mm / b)
    grid = _Grid(xz, (i0 - reach, j0 - reach), 2 * reach + 1, b, width_mm, rho_mm)
    best = around
    i, j = i0, j0
    for _ in range(moves + 1):
        corner = (i - i0 + reach - half, j - j0 + reach - half)
        win = grid.vote(corner, 2 * half + 1)
        c = int(
            np.argmax(np.where(grid.voted[win], grid.score_of[win], -np.inf))
        )  # row-major: the first maximum
        ci, cj = divmod(c, 2 * half + 1)
        s, t = i - half + ci, j - half + cj
        best = Circle(
            float(grid.r_of[win][ci, cj]), float(s * b), float(t * b), float(grid.score_of[win][ci, cj])
        )
        if max(abs(s - i), abs(t - j)) < half:
            break
        i, j = s, t
    return best


SCREEN_MARGIN = 1e-3  # cells screened within this share of the best are voted exactly
SCREEN_R_MM = 1e-3  # the screen's radius is this close to the float64 one (measured: 2e-4 mm)


class _Grid:
    """Every cell a walk can reach: its bound (per block), float32 screen and float64 vote, each made once.

    The values are read only where the masks say they were written: kept arrays, not new ones.
    """

    def __init__(
        self, xz: np.ndarray, origin: tuple[int, int], size: int, b: float, width_mm: float, rho_mm: float
    ) -> None:
        self.xz, self.origin, self.b, self.width_mm, self.rho_mm = xz, origin, b, width_mm, rho_mm
        self.w2 = 2.0 * width_mm**2
        shape = (size, size)
        self.r_of, self.score_of, self.screen_of = (
            scratch(name, shape, np.float64) for name in ("r_of", "score_of", "screen_of")
        )
        self.voted, self.screened = np.zeros(shape, bool), np.zeros(shape, bool)
        blocks = -(-size // BLOCK)
        self.bound_of = scratch("bound_of", (blocks, blocks), np.float64)
        self.bounded = np.zeros((blocks, blocks), bool)

    def vote(self, corner: tuple[int, int], n: int) -> tuple[slice, slice]:
        """Vote the window of n x n cells at `corner` (grid indices) until its winner is known; its slice."""
        win = np.s_[corner[0] : corner[0] + n, corner[1] : corner[1] + n]
        bound = self._window_bounds(corner, n)
        # a first score to prune by: the float64 vote of the best-bounded blocks' centre cells
        rows, cols = (np.arange(c, c + n) % BLOCK == BLOCK // 2 for c in corner)
        centres = np.where(rows[:, None] & cols[None, :], bound, -np.inf)
        top = np.partition(centres.ravel(), -SEED_BLOCKS)[-SEED_BLOCKS]
        self._vote(win, corner, (centres >= top) & np.isfinite(centres))
        # no cell whose bound is below a score voted in this window can win it
        floor = float(np.max(self.score_of[win], where=self.voted[win], initial=-np.inf))
        may_win = bound >= floor - 1e-9
        self._screen(win, corner, may_win)
        self._vote_exactly(win, corner, may_win)
        return win

    def _window_bounds(self, corner: tuple[int, int], n: int) -> np.ndarray:
        """The bound of every cell of the window: its block's (bounding the blocks not bounded yet)."""
        blk = np.s_[
            corner[0] // BLOCK : (corner[0] + n - 1) // BLOCK + 1,
            corner[1] // BLOCK : (corner[1] + n - 1) // BLOCK + 1,
        ]
        new = ~self.bounded[blk]
        if new.any():
            bi, bj = np.nonzero(new)
            bi += blk[0].start
            bj += blk[1].start
            centre = BLOCK // 2
            s_mm = (self.origin[0] + bi * BLOCK + centre) * self.b
            t_mm = (self.origin[1] + bj * BLOCK + centre) * self.b
            self.bound_of[bi, bj] = _block_bounds(self.xz, s_mm, t_mm, centre * self.b, self.width_mm)
            self.bounded[blk] = True
        cells = np.repeat(np.repeat(self.bound_of[blk], BLOCK, axis=0), BLOCK, axis=1)
        oi, oj = corner[0] - blk[0].start * BLOCK, corner[1] - blk[1].start * BLOCK
        return cells[oi : oi + n, oj : oj + n]

    def _screen(self, win: tuple[slice, slice], corner: tuple[int, int], cells: np.ndarray) -> None:
        """Score in float32 the window's `cells` not screened yet."""
        new = cells & ~self.screened[win]
        if new.any():
            ii, jj = np.nonzero(new)
            s_mm = (ii + self.origin[0] + corner[0]) * self.b
            t_mm = (jj + self.origin[1] + corner[1]) * self.b
            r32, s32 = _kernel_votes(self.xz, s_mm, t_mm, self.w2, np.float32)
            s32[(r32 < self.b - SCREEN_R_MM) | (r32 > self.rho_mm + SCREEN_R_MM)] = -1.0
            self.screen_of[win][new] = s32
            self.screened[win] |= new

    def _vote_exactly(self, win: tuple[slice, slice], corner: tuple[int, int], cells: np.ndarray) -> None:
        """Vote in float64 every one of the window's (screened) `cells` that may win, by the float32 screen.

        The screen's scores are within about 1e-5 of the exact ones (relative; measured on the
        bench's arcs), so cells screened more than SCREEN_MARGIN below the best cannot win. That is
        checked every time: the largest screen error seen on the cells voted exactly, times 10,
        must keep every cell left out below the best exact score, or those cells are voted too.
        The winner among `cells` and its radius are therefore the float64 vote's, as if every
        one of them had been voted.
        """
        screen = np.where(cells, self.screen_of[win], -np.inf)
        exact = self.voted[win] & cells
        top = float(screen.max())
        todo = cells & ~exact & (screen >= top - SCREEN_MARGIN * abs(top) - 1e-9)
        while todo.any():
            self._vote(win, corner, todo)
            exact = self.voted[win] & cells
            voted_scores = self.score_of[win][exact]
            err = float(np.abs(screen[exact] - voted_scores).max())
            todo = cells & ~exact & (screen + 10.0 * err + 1e-9 >= float(voted_scores.max()))

    def _vote(self, win: tuple[slice, slice], corner: tuple[int, int], cells: np.ndarray) -> None:
        """Vote in float64 the window's `cells` not voted yet."""
        new = cells & ~self.voted[win]
        if new.any():
            ii, jj = np.nonzero(new)
            s_mm = (ii + self.origin[0] + corner[0]) * self.b
            t_mm = (jj + self.origin[1] + corner[1]) * self.b
            r, score = _kernel_votes(self.xz, s_mm, t_mm, self.w2, np.float64)
            score[(r < self.b) | (r > self.rho_mm)] = -1.0
            self.r_of[win][ii, jj], self.score_of[win][ii, jj] = r, score
            self.voted[win] |= new


def _block_bounds(
    xz: np.ndarray, s_mm: np.ndarray, t_mm: np.ndarray, half_mm: float, width_mm: float
) -> np.ndarray:
    """A bound on the kernel score, at any radius, of every cell within half_mm (in s and t) of each centre.

    A cell c = c0 + e of the block sees point i at |x_i - c| = d_i - u_i.e + q_i, where d_i and u_i
    are the distance and unit direction from the centre c0 and 0 <= q_i <= |e|^2 / 2(d_i - |e|).
    The part u0.e common to all points (u0 their mean direction) shifts every distance alike, as
    a change of r does, so at any r the votes within tau of r at c are at most the most points
    within tau + spread of one radius at c0, with spread = max_i |(u_i - u0).e| + max q_i. The
    Gaussian vote is at most exp(-tau_{j-1}^2 / 2w^2) within tau_j (a staircase over BOUND_STEPS),
    which turns those counts into a bound on the score. The counts come from the centre's sorted
    distances: m points fit within 2 tau when some m consecutive ones span at most 2 tau.
    """
    # (blocks, points) arrays, a coordinate each: numpy's inner loops over pairs are slow
    dx = np.subtract.outer(-s_mm, -xz[:, 0])
    dz = np.subtract.outer(-t_mm, -xz[:, 1])
    d = np.sqrt(dx * dx + dz * dz)
    dx /= d
    dz /= d
    u0x, u0z = dx.sum(axis=1), dz.sum(axis=1)
    norm = np.sqrt(u0x * u0x + u0z * u0z)
    dx -= (u0x / norm)[:, None]
    dz -= (u0z / norm)[:, None]
    e2 = 2.0 * half_mm**2  # the block's corner
    near = d.min(axis=1) - np.sqrt(e2)
    spread = half_mm * (np.abs(dx) + np.abs(dz)).max(axis=1)
    spread += np.where(near > 0.0, e2 / (2.0 * np.maximum(near, 1e-300)), np.inf) + BOUND_SLACK_MM
    n = xz.shape[0]
    srt = np.sort(d, axis=1).T.copy()  # (points, blocks): a row of sorted distances per rank
    tau = width_mm * BOUND_STEPS
    reach = 2.0 * (tau[:, None] + spread[None, :])  # (steps, blocks)
    # the span of the m closest-together distances, for the tested m (ascending), in one gather
    m, first, last, starts = _count_tests(n)
    span = np.minimum.reduceat(srt[last] - srt[first], starts, axis=0)
    # at most one point fewer than the fewest tested that do not fit (counts round up between
    # tests, which keeps the bound a bound), or every point
    fails = span[:, None, :] > reach[None, :, :]
    count = np.where(fails.any(axis=0), m[np.argmax(fails, axis=0)] - 1.0, float(n))
    vote = np.exp(-(tau**2) / (2.0 * width_mm**2))
    weight = np.concatenate(([1.0], vote[:-1])) - vote
    return weight @ count + n * vote[-1]


@functools.cache
def _count_tests(n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(the tested counts m, ascending; the first and last rank of every run of m consecutive
    sorted distances; where each m's runs start among them) for n points."""
    m = np.array(sorted({n - k for k in COUNT_TESTS if n - k >= 2}))
    first = np.concatenate([np.arange(n - k + 1) for k in m])
    return m, first, first + np.repeat(m - 1, n - m + 1), np.concatenate(([0], np.cumsum(n - m + 1)[:-1]))


CHUNK_CELLS = 1024  # cells voted at once: temporaries of a few 100 kB and few calls (256: 25 % slower)


def _kernel_votes(
    xz: np.ndarray, s_mm: np.ndarray, t_mm: np.ndarray, w2: float, dtype: type = np.float64
) -> tuple[np.ndarray, np.ndarray]:
    """(r, score) of centres (s, t): three mean-shift steps of the spread votes from the median distance.

    In float32 it is the screen (three times faster); the scores that decide are float64. The
    cells go CHUNK_CELLS at a time, each pass over a block that stays in the cache, and a row's
    sums are matrix-vector products.
    """
    xz, s_mm, t_mm = (np.asarray(v, dtype=dtype) for v in (xz, s_mm, t_mm))
    n = xz.shape[0]
    r_of, score_of = np.empty(s_mm.size, dtype), np.empty(s_mm.size, dtype)
    ones = np.ones(n, dtype)
    tiny = 1e-300 if dtype == np.float64 else 1e-30  # no vote at all: no division by zero
    as_int = np.int64 if dtype == np.float64 else np.int32
    for a in range(0, s_mm.size, CHUNK_CELLS):
        d = np.subtract.outer(s_mm[a : a + CHUNK_CELLS], xz[:, 0])
        k = np.subtract.outer(t_mm[a : a + CHUNK_CELLS], xz[:, 1])
        d *= d
        k *= k
        d += k
        np.sqrt(d, out=d)
        # the median, as np.median takes it, without its overhead per call; distances are >= 0, so
        # their bits sort as integers do, and numpy sorts integers a third faster than floats
        srt = np.sort(d.view(as_int), axis=1).view(dtype)
        r = srt[:, n // 2] if n % 2 else (srt[:, n // 2 - 1] + srt[:, n // 2]) / 2.0
        for _ in range(3):
            _spread(d, r, w2, k)
            r = np.einsum("cn,cn->c", k, d) / np.maximum(k @ ones, tiny)
        r_of[a : a + CHUNK_CELLS] = r
        score_of[a : a + CHUNK_CELLS] = _spread(d, r, w2, k) @ ones
    return r_of, score_of


def _spread(d: np.ndarray, r: np.ndarray, w2: float, out: np.ndarray) -> np.ndarray:
    """exp(-(d - r)^2 / w2) per cell and point, in place."""
    np.subtract(d, r[:, None], out=out)
    np.square(out, out=out)
    out *= out.dtype.type(-1.0 / w2)
    return np.exp(out, out=out)
