"""First-order adaptive windowing (FOAW): the slope of the longest window a line fits.

Janabi-Sharifi, Hayward and Chen, "Discrete-time adaptive windowing for velocity estimation",
IEEE Trans. Control Systems Technology 8(6), 2000.

With ``y`` the encoder angle (counts times ``delta = 2 pi / counts_per_rev``), ``T`` the tick
and ``d = noise_bound_counts * delta`` the bound on the position noise, window ``n``
(``1 <= n <= N = window_max``, limited by the samples seen) holds the samples ``y[k-n] .. y[k]``
and a line is drawn through it:

* end-fit (``fit="end"``): the line through ``y[k]`` and ``y[k-n]``,

      b_n = (y[k] - y[k-n]) / (n T)

* best-fit (``fit="best"``): the least-squares line through the ``n + 1`` samples, which passes
  through their mean point (mean time, mean angle),

      b_n = sum_{i=0..n} (n - 2i) y[k-i] / (T n (n+1) (n+2) / 6)

  This follows the paper. Some public implementations instead draw the best-fit line through
  ``y[k]`` with the least-squares slope; that is not what is done here.

Window ``n`` is accepted if every one of its samples lies within ``d`` of its line,
``|y[k-j] - line(t[k-j])| <= d`` for ``j = 0..n`` (a sample exactly at ``d`` is inside). ``n``
grows from 1 while the window is accepted, stops at the first rejected one, and the estimate is
the slope of the last accepted window; ``n = 1`` is always accepted (both of its samples are on
either line). Before two samples exist the output is 0.

The arithmetic is on counts, in Python integers, ``nb = noise_bound_counts``:

* end-fit: with ``s_j = c[k] - c[k-j]`` the test of sample ``j`` is ``|j s_n / n - s_j| <= nb``,
  i.e. the slope ``s_n / n`` (counts per tick) lies in ``[(s_j - nb) / j, (s_j + nb) / j]``. The
  intersection of these intervals over the interior ``j < n`` is narrowed as ``n`` grows, so an
  update costs O(N) rather than the O(N^2) of testing every sample of every window. Every bound is
  scaled by ``Q L``, with ``nb = P / Q`` exactly (the float's own ratio) and ``L = lcm(1..N)``, so
  that window ``n``'s slope is the integer ``b_n = s_n Q L / n`` and a bound ``b_j -+ P L / j``, where
  ``b_j`` is window ``j``'s slope, already computed when window ``j`` was: each window costs one
  multiplication, two additions and compares of integers, the tests are exact for any ``nb`` (ties,
  a sample at exactly d, are inside), and the slope is ``b_n / (Q L)``, the correctly rounded
  ``s_n / n``.
* best-fit: with ``u_i = c[k-i] - c[k]``, ``S0 = sum u_i``, ``S1 = sum (n - 2i) u_i`` and
  ``A = n (n+1) (n+2)``, the residual of sample ``i`` times ``A`` is the integer
  ``A u_i + 6 S1 i - (n (n+2) S0 + 3 n S1)``, tested against ``floor(nb A)`` (exact). ``S0`` and
  ``S1`` are updated in O(1) as ``n`` grows, but every sample is tested again for every window:
  O(N^2) per update at worst (a straight run, every window accepted), against the end-fit's
  O(N).

The estimate is ``delta / T`` times a slope in counts per tick: on a ramp of whole counts it is
the finite difference's number bit for bit.
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass
from fractions import Fraction
from itertools import islice

from estimation import checks
from estimation.base import Estimator, EstimatorSetup
from estimation.errors import ConfigError
from estimation.sample import Sample

__all__ = ["MAX_FOAW_WINDOW", "Foaw", "FoawFit", "FoawParams"]

#: The longest window, ticks. The end fit's exact tables hold, per window, integers of about
#: 1.44 N bits (the lcm of 1..N): they grow as N^3, 7 MB at 256 and 261 MB at 1000 (measured with
#: tracemalloc), and the best fit's search costs 1.5 ms a tick at 256 and 19 ms at 1000.
MAX_FOAW_WINDOW = 256


class FoawFit(enum.StrEnum):
    """The line drawn through a window (:attr:`FoawParams.fit`, module docstring); each member is
    the word a TOML file gives."""

    END = "end"
    BEST = "best"


@dataclass(frozen=True, kw_only=True)
class FoawParams:
    """Tunables of the adaptive window.

    Attributes
    ----------
    window_max : int
        Longest window N in ticks (integer from 1 to :data:`MAX_FOAW_WINDOW`); the estimate's
        worst delay is about N T / 2.
    noise_bound_counts : float
        Bound d on the position noise in counts (>= 0); 0.5 is the rounding band of the encoder.
    fit : FoawFit
        ``"end"`` (line through the window's end samples) or ``"best"`` (least-squares line); the
        word is accepted and stored as the member.
    """

    window_max: int = 16
    noise_bound_counts: float = 0.5
    fit: FoawFit = FoawFit.END

    def __post_init__(self) -> None:
        checks.integer_between("window_max", self.window_max, 1, MAX_FOAW_WINDOW,
                               "its exact tables grow as the cube of the window")
        checks.non_negative("noise_bound_counts", self.noise_bound_counts)
        if self.fit not in tuple(FoawFit):
            raise ConfigError("fit", self.fit, " or ".join(f"'{f}'" for f in FoawFit))
        object.__setattr__(self, "fit", FoawFit(self.fit))


class Foaw(Estimator):
    """Slope of the longest window (up to ``window_max`` ticks) whose line fits within ``d``."""

    name = "foaw"
    Params = FoawParams

    def __init__(self, setup: EstimatorSetup, params: FoawParams | None = None) -> None:
        super().__init__(setup)
        self.params = params or FoawParams()
        p = self.params
        n_max = p.window_max
        size = n_max + 1
        self._n_max = n_max
        self._size = size
        self._best = p.fit is FoawFit.BEST
        # samples held from which the end-fit's fast path runs (the best-fit never takes it)
        self._steady = n_max + 1 if self._best else n_max
        self._scale = setup.rad_per_count / setup.dt_s
        # the last N + 1 counts, written twice (at pos and pos + N + 1) so that the sample n
        # ticks back is buf[pos + N + 1 - n], with no wrap-around
        self._buf = [0] * (2 * size)
        self._next = [*range(1, size), 0]  # the slot after each slot
        # end-fit: nb = P / Q, L = lcm(1..N); slopes and bounds times Q L are integers; per number m
        # of earlier samples, the windows n = 2..m as (n, Q L / n, P L / n)
        big_p, big_q = Fraction(p.noise_bound_counts).as_integer_ratio()
        lcm = math.lcm(*range(1, size))
        self._ql = big_q * lcm
        self._pl = big_p * lcm
        self._windows = [[(n, self._ql // n, self._pl // n) for n in range(2, m + 1)] for m in range(size)]
        # best-fit: u_i = c[k-i] - c[k] (u_0 = 0), and per n the integers A = n(n+1)(n+2),
        # n(n+2) and floor(nb A), the exact integer tolerance of the integer residuals
        self._u = [0] * size
        self._a = [n * (n + 1) * (n + 2) for n in range(size)]
        self._b = [n * (n + 2) for n in range(size)]
        self._tol = [math.floor(Fraction(p.noise_bound_counts) * a) for a in self._a]
        self.reset()

    def reset(self) -> None:
        self._pos = 0  # ring slot the next sample is written to
        self._seen = 0  # earlier samples held, saturating at N

    def update(self, sample: Sample) -> float:
        c = sample.counts
        # store the newest count twice (the ring is read without wrapping)
        buf = self._buf
        pos = self._pos
        top = pos + self._size
        buf[pos] = c
        buf[top] = c
        self._pos = self._next[pos]
        m = self._seen  # samples before this one
        if m < self._steady:
            if not m:
                self._seen = 1
                return 0.0
            if m < self._n_max:
                self._seen = m + 1
            if self._best:
                return self._fit_best(c, top, m)
        # n = 1: b_1 = (y[k] - y[k-1]) / T, always accepted; times Q L
        ql = self._ql
        b = (c - buf[top - 1]) * ql
        slope = b
        # the interior sample j = 1 of window 2: (s_1 - nb) / 1 <= s_2 / 2 <= (s_1 + nb) / 1
        d = self._pl
        lo = b - d
        hi = b + d
        for n, ql_n, d in self._windows[m]:
            # b_n = (y[k] - y[k-n]) / (n T), in counts per tick, times Q L
            b = (c - buf[top - n]) * ql_n
            if b < lo or b > hi:
                break
            slope = b
            # sample j = n joins the interior of the next window: (s_j -+ nb) / j, times Q L
            x = b - d
            if x > lo:
                lo = x
            x = b + d
            if x < hi:
                hi = x
        return self._scale * (slope / ql)

    def _fit_best(self, c: int, top: int, m: int) -> float:
        """The best-fit window search for the newest count ``c`` (at ``buf[top]``), ``m`` samples before it."""
        buf = self._buf
        u = self._u
        # n = 1: the line through two samples, slope c[k] - c[k-1], always accepted
        x = buf[top - 1] - c
        u[1] = x
        s0 = x  # S0 = sum_{i=0..n} u_i
        w = x  # W = sum_{i=0..n} i u_i
        slope = float(-x)
        a_of = self._a
        b_of = self._b
        tol_of = self._tol
        for n in range(2, m + 1):
            x = buf[top - n] - c
            u[n] = x
            s0 += x
            w += n * x
            # S1 = sum (n - 2i) u_i = n S0 - 2 W; b_n = 6 S1 / A counts per tick, A = n (n+1) (n+2)
            s1 = n * s0 - 2 * w
            a = a_of[n]
            g = 6 * s1
            # A e_i = A u_i + 6 S1 i - (n (n+2) S0 + 3 n S1), accepted if |A e_i| <= nb A
            k = b_of[n] * s0 + 3 * n * s1
            tol = tol_of[n]
            lo = k - tol
            hi = k + tol
            gi = 0
            for ui in islice(u, n + 1):
                r = a * ui + gi
                if r < lo or r > hi:
                    return self._scale * slope
                gi += g
            slope = g / a
        return self._scale * slope
