"""Fuzzy numbers (membership functions, alpha cuts) and the D-operation, a fuzzy mean (section 2).

The paper defines, for a fuzzy set X with membership function mu and any f: X -> R,

    D[f] = integral f(s) mu(s) ds / integral mu(s) ds,

a weighted average of f (for f(s) = s: centre-of-gravity defuzzification; for a crisp set:
``D[f] = f(value)``). This module provides the membership functions the paper uses (triangular)
and a few others, each a small frozen value that knows its support, evaluates ``mu`` vectorised
and gives its alpha cuts, plus `d_operation` (one fuzzy variable) and `d_operation_product`
(several independent ones).

Interpretation choices, as named options:

- ``d_operation(..., method=...)``: ``"gauss"`` (default) integrates with Gauss-Legendre rules on
  each piece where mu is smooth, so it is exact (to rounding) for polynomial f on triangles and
  trapezoids; ``"quad"`` uses scipy's adaptive ``quad``; ``"alpha_cuts"`` uses the decomposition
  theorem, ``integral f mu = int_0^1 (int over the alpha cut of f) d alpha``, which the paper
  invokes ("by using D-operation and decomposition").
- Several fuzzy variables: the joint membership is the product of the marginals (independent
  fuzzy variables), so `d_operation_product` of an f of one variable equals `d_operation` of it.
- A `Crisp` value is the limit of ever narrower sets: ``D[f] = f(value)`` (Remark 1).
"""

from __future__ import annotations

import abc
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from delta_arc import _validate as v
from delta_arc.errors import ConfigError, ShapeError

#: Gauss-Legendre nodes per smooth piece used by default: exact for polynomials of degree 62
#: times a piecewise-linear mu, and accurate to ~1e-15 for the Gaussian set.
DEFAULT_NODES = 32

#: Largest tensor grid `d_operation_product` builds before asking for fewer nodes.
MAX_PRODUCT_POINTS = 4_000_000

#: Quadrature methods of `d_operation`.
METHODS = ("gauss", "quad", "alpha_cuts")


class FuzzySet(abc.ABC):
    """A fuzzy number on the real line: a membership function mu with compact support."""

    @property
    @abc.abstractmethod
    def support(self) -> tuple[float, float]:
        """Closed support ``(low, high)``: mu is zero outside it."""

    @abc.abstractmethod
    def mu(self, x: np.ndarray | float) -> np.ndarray:
        """Membership grade, vectorised.

        Args:
            x: Points of any shape.

        Returns:
            mu(x) in [0, 1], same shape as ``x``.
        """

    @abc.abstractmethod
    def alpha_cut(self, alpha: float) -> tuple[float, float]:
        """The alpha cut ``{x : mu(x) >= alpha}`` as a closed interval.

        Args:
            alpha: Level in [0, 1]; 0 gives the (closed) support.

        Returns:
            ``(lo, hi)``.

        Raises:
            ConfigError: If alpha is outside [0, 1].
        """

    @property
    def breakpoints(self) -> tuple[float, ...]:
        """Sorted points between which mu is smooth, support ends included."""
        return self.support

    def _alpha_breakpoints(self) -> tuple[float, ...]:
        """Levels in (0, 1) at which an alpha cut's end stops being smooth in alpha."""
        return ()

    def quadrature(self, nodes: int = DEFAULT_NODES) -> tuple[np.ndarray, np.ndarray]:
        """A rule ``sum(w * f(x))`` that approximates D[f].

        Gauss-Legendre on every piece between `breakpoints`, weights multiplied by mu and
        normalised to sum to one.

        Args:
            nodes: Gauss-Legendre nodes per piece (>= 1).

        Returns:
            Points x (m,) and weights w (m,), w >= 0, sum(w) = 1; both read-only.
        """
        n = _node_count(nodes)
        from scipy import special  # scipy loads on first use, not at import

        t, wt = special.roots_legendre(n)
        xs, ws = [], []
        pts = self.breakpoints
        for lo, hi in zip(pts[:-1], pts[1:], strict=True):
            if hi <= lo:
                continue  # a degenerate piece (e.g. a right-angled triangle) carries no mass
            half, mid = 0.5 * (hi - lo), 0.5 * (hi + lo)
            x = mid + half * t
            xs.append(x)
            ws.append(half * wt * self.mu(x))
        x = np.concatenate(xs)
        w = np.concatenate(ws)
        w = w / w.sum()
        return v.read_only(x), v.read_only(w)

    def area(self) -> float:
        """Integral of mu over the line (the set's cardinality) [units of x]."""
        from scipy import integrate

        pts = self.breakpoints
        return float(
            sum(
                integrate.quad(self.mu, lo, hi)[0]
                for lo, hi in zip(pts[:-1], pts[1:], strict=True)
                if hi > lo
            )
        )

    def mean(self) -> float:
        """Centre of gravity D[x] (closed form where the subclass has one)."""
        return d_operation(lambda x: x, self)


@dataclass(frozen=True)
class Triangular(FuzzySet):
    """Triangular fuzzy number "close to ``peak``" on ``[low, high]`` (the paper's sets).

    mu rises linearly from 0 at ``low`` to 1 at ``peak`` and falls to 0 at ``high``;
    ``peak`` may equal an end (a right-angled triangle).

    Attributes:
        low: Left end of the support.
        peak: The point with mu = 1.
        high: Right end of the support.
    """

    low: float
    peak: float
    high: float

    def __post_init__(self) -> None:
        low = v.finite("Triangular.low", self.low)
        peak = v.finite("Triangular.peak", self.peak)
        high = v.finite("Triangular.high", self.high)
        _check_support("Triangular", low, high)
        if not low <= peak <= high:
            raise ConfigError("Triangular.peak", self.peak, f"in the support [{low:g}, {high:g}]")
        for name, x in (("low", low), ("peak", peak), ("high", high)):
            object.__setattr__(self, name, x)

    @property
    def support(self) -> tuple[float, float]:
        """Closed support ``(low, high)``."""
        return (self.low, self.high)

    @property
    def breakpoints(self) -> tuple[float, ...]:
        """``(low, peak, high)``: mu is linear between them."""
        return (self.low, self.peak, self.high)

    def mu(self, x: np.ndarray | float) -> np.ndarray:
        """Membership grade, vectorised (see `FuzzySet.mu`)."""
        x = np.asarray(x, dtype=float)
        with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
            rise = (x - self.low) / (self.peak - self.low)
            fall = (self.high - x) / (self.high - self.peak)
        out = np.where(x <= self.peak, rise, fall)
        out = np.where(x == self.peak, 1.0, out)  # also covers peak at an end (0/0 above)
        return np.clip(np.nan_to_num(out, nan=0.0), 0.0, 1.0)

    def alpha_cut(self, alpha: float) -> tuple[float, float]:
        """Alpha cut ``[low + alpha (peak - low), high - alpha (high - peak)]``."""
        a = v.in_range("alpha", alpha, 0.0, 1.0)
        return (self.low + a * (self.peak - self.low), self.high - a * (self.high - self.peak))

    def area(self) -> float:
        """Integral of mu: ``(high - low) / 2``."""
        return 0.5 * (self.high - self.low)

    def moment(self, k: int) -> float:
        """Closed-form D[x^k], the k-th raw moment of mu (exact, no quadrature).

        Args:
            k: Non-negative integer power.

        Returns:
            ``integral x^k mu / integral mu``.
        """
        if int(k) != k or k < 0:
            raise ConfigError("k", k, "a non-negative integer")
        k = int(k)
        a, b, c = self.low, self.peak, self.high
        # Expanding x^k about the peak b on each edge, with mu = 1 - s along the edge, gives
        # D[x^k] = 2 sum_j C(k, j) b^(k-j) h_j / ((j + 1)(j + 2)),
        # h_j = ((c - b)^(j+1) - (a - b)^(j+1)) / (c - a) = sum_i (c - b)^i (a - b)^(j-i):
        # no cancellation for narrow triangles far from 0, no division by a zero-width edge.
        up, down = c - b, a - b
        total = 0.0
        for j in range(k + 1):
            h_j = sum(up**i * down ** (j - i) for i in range(j + 1))
            total += math.comb(k, j) * b ** (k - j) * h_j / ((j + 1) * (j + 2))
        return 2.0 * total

    def mean(self) -> float:
        """Centre of gravity ``(low + peak + high) / 3``."""
        return (self.low + self.peak + self.high) / 3.0

    def second_moment(self) -> float:
        """D[x^2] = ``(a^2 + b^2 + c^2 + a b + a c + b c) / 6``, (a, b, c) = (low, peak, high)."""
        a, b, c = self.low, self.peak, self.high
        return (a * a + b * b + c * c + a * b + a * c + b * c) / 6.0


@dataclass(frozen=True)
class Trapezoidal(FuzzySet):
    """Trapezoidal fuzzy number: 0 at ``a``, rising to 1 on ``[b, c]``, 0 again at ``d``.

    Attributes:
        a: Left end of the support.
        b: Left end of the core (mu = 1).
        c: Right end of the core.
        d: Right end of the support.
    """

    a: float
    b: float
    c: float
    d: float

    def __post_init__(self) -> None:
        vals = [v.finite(f"Trapezoidal.{n}", getattr(self, n)) for n in "abcd"]
        a, b, c, d = vals
        _check_support("Trapezoidal", a, d, low_name="a", high_name="d")
        if not a <= b <= c <= d:
            raise ConfigError(
                "Trapezoidal",
                (self.a, self.b, self.c, self.d),
                "a <= b <= c <= d (the core [b, c] inside the support [a, d])",
            )
        for n, x in zip("abcd", vals, strict=True):
            object.__setattr__(self, n, x)

    @property
    def support(self) -> tuple[float, float]:
        """Closed support ``(a, d)``."""
        return (self.a, self.d)

    @property
    def breakpoints(self) -> tuple[float, ...]:
        """``(a, b, c, d)``: mu is linear between them."""
        return (self.a, self.b, self.c, self.d)

    def mu(self, x: np.ndarray | float) -> np.ndarray:
        """Membership grade, vectorised (see `FuzzySet.mu`)."""
        x = np.asarray(x, dtype=float)
        with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
            rise = (x - self.a) / (self.b - self.a)
            fall = (self.d - x) / (self.d - self.c)
        out = np.where(x < self.b, rise, np.where(x > self.c, fall, 1.0))
        return np.clip(np.nan_to_num(out, nan=0.0), 0.0, 1.0)

    def alpha_cut(self, alpha: float) -> tuple[float, float]:
        """Alpha cut ``[a + alpha (b - a), d - alpha (d - c)]``."""
        al = v.in_range("alpha", alpha, 0.0, 1.0)
        return (self.a + al * (self.b - self.a), self.d - al * (self.d - self.c))

    def area(self) -> float:
        """Integral of mu: ``(d + c - b - a) / 2``."""
        return 0.5 * (self.d + self.c - self.b - self.a)

    def mean(self) -> float:
        """Centroid ``((d^2 + c d + c^2) - (a^2 + a b + b^2)) / (3 (d + c - a - b))``."""
        a, b, c, d = self.a, self.b, self.c, self.d
        return ((d * d + c * d + c * c) - (a * a + a * b + b * b)) / (3.0 * (d + c - a - b))


@dataclass(frozen=True)
class TruncatedGaussian(FuzzySet):
    """Gaussian bell ``exp(-(x - peak)^2 / (2 sigma^2))`` cut to the support ``[low, high]``.

    Attributes:
        peak: Centre of the bell (mu = 1); must lie in the support.
        sigma: Width (> 0), in the units of x.
        low: Left end of the support.
        high: Right end of the support.
    """

    peak: float
    sigma: float
    low: float
    high: float

    def __post_init__(self) -> None:
        m = v.finite("TruncatedGaussian.peak", self.peak)
        s = v.positive("TruncatedGaussian.sigma", self.sigma)
        low = v.finite("TruncatedGaussian.low", self.low)
        high = v.finite("TruncatedGaussian.high", self.high)
        _check_support("TruncatedGaussian", low, high)
        if not low <= m <= high:
            raise ConfigError(
                "TruncatedGaussian.peak",
                self.peak,
                f"in the support [{low:g}, {high:g}] (the peak must have mu = 1)",
            )
        for name, x in (("peak", m), ("sigma", s), ("low", low), ("high", high)):
            object.__setattr__(self, name, x)

    @property
    def support(self) -> tuple[float, float]:
        """Closed support ``(low, high)``."""
        return (self.low, self.high)

    def mu(self, x: np.ndarray | float) -> np.ndarray:
        """Membership grade, vectorised (see `FuzzySet.mu`)."""
        x = np.asarray(x, dtype=float)
        bell = np.exp(-0.5 * ((x - self.peak) / self.sigma) ** 2)
        return np.where((x >= self.low) & (x <= self.high), bell, 0.0)

    def alpha_cut(self, alpha: float) -> tuple[float, float]:
        """Alpha cut ``peak +- sigma sqrt(-2 ln alpha)``, clipped to the support."""
        al = v.in_range("alpha", alpha, 0.0, 1.0)
        if al == 0.0:
            return self.support
        half_width = self.sigma * math.sqrt(-2.0 * math.log(al))
        return (
            max(self.low, self.peak - half_width),
            min(self.high, self.peak + half_width),
        )

    def _alpha_breakpoints(self) -> tuple[float, ...]:
        ends = self.mu(np.array([self.low, self.high]))
        return tuple(sorted(float(e) for e in ends if 0.0 < e < 1.0))

    def area(self) -> float:
        """Integral of mu: ``sigma sqrt(pi/2) [erf(z_high) - erf(z_low)]``."""
        z = np.array([self.low, self.high]) - self.peak
        from scipy import special

        erf = special.erf(z / (math.sqrt(2.0) * self.sigma))
        return float(self.sigma * math.sqrt(math.pi / 2.0) * (erf[1] - erf[0]))

    def mean(self) -> float:
        """Centre of gravity ``peak + sigma^2 (mu(low) - mu(high)) / area``."""
        ends = self.mu(np.array([self.low, self.high]))
        return float(self.peak + self.sigma**2 * (ends[0] - ends[1]) / self.area())


@dataclass(frozen=True)
class Crisp(FuzzySet):
    """A crisp (exactly known) value: mu = 1 at ``value`` only, and ``D[f] = f(value)``.

    Attributes:
        value: The value.
    """

    value: float

    def __post_init__(self) -> None:
        object.__setattr__(self, "value", v.finite("Crisp.value", self.value))

    @property
    def support(self) -> tuple[float, float]:
        """``(value, value)``."""
        return (self.value, self.value)

    def mu(self, x: np.ndarray | float) -> np.ndarray:
        """1 at ``value``, 0 elsewhere."""
        return (np.asarray(x, dtype=float) == self.value).astype(float)

    def alpha_cut(self, alpha: float) -> tuple[float, float]:
        """``(value, value)`` for every alpha."""
        v.in_range("alpha", alpha, 0.0, 1.0)
        return self.support

    def quadrature(self, nodes: int = DEFAULT_NODES) -> tuple[np.ndarray, np.ndarray]:
        """The one-point rule ``f(value)``."""
        _node_count(nodes)
        return v.read_only(np.array([self.value])), v.read_only(np.array([1.0]))

    def area(self) -> float:
        """0: a single point has no width (D is defined as the limit, ``f(value)``)."""
        return 0.0

    def mean(self) -> float:
        """The value itself."""
        return self.value


def d_operation(
    f: Callable[[np.ndarray], np.ndarray | float],
    fuzzy_set: FuzzySet,
    *,
    method: str = "gauss",
    nodes: int = DEFAULT_NODES,
) -> float:
    """The D-operation ``D[f] = integral f mu / integral mu`` over one fuzzy variable.

    Args:
        f: Vectorised function: an array of points in, an array of the same shape (or a
            scalar, for a constant) out.
        fuzzy_set: The fuzzy variable's membership function.
        method: ``"gauss"`` (piecewise Gauss-Legendre; exact for polynomial f on triangles and
            trapezoids), ``"quad"`` (scipy adaptive quadrature) or ``"alpha_cuts"``
            (decomposition theorem: alpha cuts integrated over alpha).
        nodes: Gauss-Legendre nodes per smooth piece (``"gauss"``, ``"alpha_cuts"``).

    Returns:
        D[f].

    Raises:
        ConfigError: Unknown method, bad node count, or a non-finite f.
        ShapeError: If f returns an array that does not match its input.
    """
    v.one_of("method", method, METHODS)
    _node_count(nodes)
    if isinstance(fuzzy_set, Crisp):
        return _scalar_result(f, np.array([fuzzy_set.value]))
    if method == "gauss":
        x, w = fuzzy_set.quadrature(nodes)
        return _finite_result(float(np.dot(w, _evaluate(f, x))))
    if method == "quad":
        return _d_quad(f, fuzzy_set)
    return _d_alpha_cuts(f, fuzzy_set, nodes)


def d_operation_product(
    f: Callable[..., np.ndarray | float],
    fuzzy_sets: Sequence[FuzzySet],
    *,
    nodes: int = 16,
) -> float:
    """The D-operation over several independent fuzzy variables (product membership).

    ``D[f] = integral f(x_1..x_k) prod_i mu_i(x_i) dx / integral prod_i mu_i(x_i) dx``, computed
    on the tensor product of each set's `FuzzySet.quadrature` rule (a `Crisp` variable adds one
    point). Cost grows as (points per variable)^k.

    Args:
        f: Vectorised function of k arguments; it receives k mutually broadcastable arrays
            (open grid) and returns their broadcast shape (or something broadcastable to it).
        fuzzy_sets: The k fuzzy variables, in the order of f's arguments.
        nodes: Gauss-Legendre nodes per smooth piece of each variable.

    Returns:
        D[f].

    Raises:
        ConfigError: No sets, too large a grid, or a non-finite f.
        ShapeError: If f's output does not broadcast to the grid.
    """
    sets = tuple(fuzzy_sets)
    if not sets:
        raise ConfigError("fuzzy_sets", sets, "at least one fuzzy set")
    rules = [s.quadrature(nodes) for s in sets]
    shape = tuple(len(x) for x, _ in rules)
    points = math.prod(shape)
    if points > MAX_PRODUCT_POINTS:
        raise ConfigError(
            "nodes",
            nodes,
            f"a grid of at most {MAX_PRODUCT_POINTS} points (got {points})",
            "pass fewer nodes, or mark variables that do not matter as Crisp",
        )
    grids = np.ix_(*[x for x, _ in rules])
    values = np.asarray(f(*grids), dtype=float)
    try:
        values = np.broadcast_to(values, shape)
    except ValueError:
        raise ShapeError("f(*grids)", values.shape, shape) from None
    for w in reversed([w for _, w in rules]):  # contract the last axis each time
        values = values @ w
    return _finite_result(float(values))


# --- helpers -------------------------------------------------------------------------------------


def _check_support(
    kind: str, low: float, high: float, low_name: str = "low", high_name: str = "high"
) -> None:
    if not high > low:
        raise ConfigError(
            f"{kind}.{high_name}",
            high,
            f"> {low_name} = {low:g} (a non-empty support)",
            "use Crisp(value) for an exactly known number",
        )


def _node_count(nodes: int) -> int:
    if int(nodes) != nodes or nodes < 1:
        raise ConfigError("nodes", nodes, "an integer >= 1")
    return int(nodes)


def _evaluate(f: Callable[[np.ndarray], np.ndarray | float], x: np.ndarray) -> np.ndarray:
    values = np.asarray(f(x), dtype=float)
    try:
        return np.broadcast_to(values, x.shape)
    except ValueError:
        raise ShapeError("f(x)", values.shape, x.shape) from None


def _finite_result(value: float) -> float:
    if not math.isfinite(value):
        raise ConfigError("f", value, "finite values on the support of the fuzzy set")
    return value


def _scalar_result(f: Callable[[np.ndarray], np.ndarray | float], x: np.ndarray) -> float:
    return _finite_result(float(_evaluate(f, x)[0]))


def _d_quad(f: Callable[[np.ndarray], np.ndarray | float], fuzzy_set: FuzzySet) -> float:
    from scipy import integrate

    pts = fuzzy_set.breakpoints
    num = den = 0.0
    for lo, hi in zip(pts[:-1], pts[1:], strict=True):
        if hi <= lo:
            continue
        num += integrate.quad(
            lambda s: _scalar_result(f, np.array([s])) * float(fuzzy_set.mu(s)), lo, hi
        )[0]
        den += integrate.quad(lambda s: float(fuzzy_set.mu(s)), lo, hi)[0]
    return _finite_result(num / den)


def _d_alpha_cuts(
    f: Callable[[np.ndarray], np.ndarray | float], fuzzy_set: FuzzySet, nodes: int
) -> float:
    # integral f mu dx = int_0^1 (int_{cut(alpha)} f dx) d alpha  (decomposition theorem), and
    # integral mu dx = int_0^1 |cut(alpha)| d alpha; alpha in [0, 1] is split where a cut's end
    # has a kink so that the outer Gauss rule sees smooth pieces.
    from scipy import special

    t, wt = special.roots_legendre(nodes)
    levels = (0.0, *fuzzy_set._alpha_breakpoints(), 1.0)
    num = den = 0.0
    for a0, a1 in zip(levels[:-1], levels[1:], strict=True):
        half, mid = 0.5 * (a1 - a0), 0.5 * (a1 + a0)
        for alpha, walpha in zip(mid + half * t, half * wt, strict=True):
            lo, hi = fuzzy_set.alpha_cut(float(alpha))
            h, c = 0.5 * (hi - lo), 0.5 * (hi + lo)
            num += walpha * h * float(np.dot(wt, _evaluate(f, c + h * t)))
            den += walpha * (hi - lo)
    return _finite_result(num / den)
