"""The variants of a sweep: grid axes (``--grid``) and random axes (``--random``), crossed.

A grid axis lists the values of one dotted parameter::

    NAME=a:b:step       a, a + step, ... up to b inclusive (b is kept when it is on the grid)
    NAME=v1,v2,...      the values as written (each read as YAML, as ``--set`` reads it)

A random axis draws ``--samples N`` values of one dotted parameter from a distribution::

    uniform(a,b)   normal(mu,sigma)   loguniform(a,b)   integers(a,b)   choice(v1,v2,...)

An argument written with ``%`` is relative to the file's own value of the parameter, p0:
``uniform(-20%,20%)`` draws p0 (1 + U(-0.2, 0.2)) and ``normal(0%,5%)`` draws p0 (1 + N(0, 0.05)).

The variants are the Cartesian product of the grid axes (the last axis varies fastest) with
the N random samples: the N draws are made once, from ``numpy.random.default_rng(seed)``,
axis after axis in the order given, and every grid point runs the same N samples (common
random numbers: a difference between two grid points is not sampling noise). Variant ``i``
is grid point ``i // N`` with sample ``i % N``; the same specification and seed give the
same variants.
"""
from __future__ import annotations

import itertools
import math
import re
from dataclasses import dataclass
from typing import Any, Callable, Iterator, Mapping, Sequence

import numpy as np

from feed_axis_sim.params import ParameterError, parse_value

__all__ = ["GridAxis", "RandomAxis", "Space", "parse_grid", "parse_random", "DISTRIBUTIONS"]

#: distribution name -> number of arguments (None: one or more)
DISTRIBUTIONS: dict[str, int | None] = {"uniform": 2, "normal": 2, "loguniform": 2, "integers": 2, "choice": None}

_NUMBER = re.compile(r"^[-+]?(\d+\.?\d*|\.\d+)([eE][-+]?\d+)?$")


def _split(item: str, flag: str) -> tuple[str, str]:
    name, sep, rhs = item.partition("=")
    if not sep or not name.strip() or not rhs.strip():
        raise ParameterError(flag, f"expected NAME=VALUES, got '{item}'")
    return name.strip(), rhs.strip()


@dataclass(frozen=True)
class GridAxis:
    """One ``--grid`` axis.

    Attributes
    ----------
    name : str
        Dotted parameter name.
    spec : str
        The axis as written after ``NAME=``.
    values : tuple
        The values in order (as the schema converts them once validated).
    """

    name: str
    spec: str
    values: tuple[Any, ...]


@dataclass(frozen=True)
class RandomAxis:
    """One ``--random`` axis: ``dist(args)``; ``relative`` when the arguments are in %."""

    name: str
    spec: str
    dist: str
    args: tuple[Any, ...]
    relative: bool

    def draw(self, rng: np.random.Generator, n: int, nominal: Any) -> list[Any]:
        """``n`` values of this axis from ``rng`` (``nominal``: the file's value, for % arguments)."""
        if self.dist == "choice":
            idx = rng.integers(0, len(self.args), size=n)
            return [self.args[int(i)] for i in idx]
        a, b = self.args
        if self.dist == "integers":
            return [int(v) for v in rng.integers(int(a), int(b), size=n, endpoint=True)]
        if self.dist == "uniform":
            x = rng.uniform(a, b, size=n)
        elif self.dist == "normal":
            x = rng.normal(a, b, size=n)
        else:                                   # loguniform
            x = np.exp(rng.uniform(math.log(a), math.log(b), size=n))
        if self.relative:
            if isinstance(nominal, bool) or not isinstance(nominal, (int, float)):
                raise ParameterError(self.name, f"'{self.spec}' is relative (%) to the file's value, and the "
                                     f"file gives {'none' if nominal is None else repr(nominal)}: write it "
                                     "in the file or give absolute values")
            x = float(nominal) * (1.0 + x)
        return [float(v) for v in x]


def parse_grid(item: str) -> GridAxis:
    """A ``--grid NAME=a:b:step | NAME=v1,v2,...`` item."""
    name, rhs = _split(item, "--grid")
    if ":" in rhs and "," not in rhs and not rhs.startswith(("[", "{", "'", '"')):
        parts = rhs.split(":")
        if len(parts) != 3 or not all(_NUMBER.match(p.strip()) for p in parts):
            raise ParameterError(name, f"--grid range '{rhs}': expected a:b:step with numbers")
        texts = [p.strip() for p in parts]
        integral = all(re.fullmatch(r"[-+]?\d+", t) for t in texts)
        a, b, step = (int(t) if integral else float(t) for t in texts)
        if not step > 0 or b < a:
            raise ParameterError(name, f"--grid range '{rhs}': needs a <= b and step > 0")
        n = int(math.floor((b - a) / step * (1.0 + 1e-12) + 1e-9)) + 1
        values: tuple[Any, ...] = tuple(a + i * step for i in range(n))
    else:
        values = tuple(parse_value(v.strip()) for v in rhs.split(","))
        if any(v is None for v in values):
            raise ParameterError(name, f"--grid values '{rhs}': an empty value")
    return GridAxis(name, rhs, values)


def parse_random(item: str) -> RandomAxis:
    """A ``--random NAME=dist(args)`` item."""
    name, rhs = _split(item, "--random")
    m = re.fullmatch(r"([a-z_]+)\((.*)\)", rhs)
    if not m or m.group(1) not in DISTRIBUTIONS:
        raise ParameterError(name, f"--random '{rhs}': expected one of "
                             + ", ".join(f"{d}(...)" for d in DISTRIBUTIONS))
    dist, inner = m.group(1), [a.strip() for a in m.group(2).split(",")]
    want = DISTRIBUTIONS[dist]
    if want is not None and len(inner) != want or not all(inner):
        raise ParameterError(name, f"--random '{rhs}': {dist} takes {want or 'one or more'} arguments")
    if dist == "choice":
        return RandomAxis(name, rhs, dist, tuple(parse_value(a) for a in inner), False)
    pct = [a.endswith("%") for a in inner]
    if any(pct) and not all(pct):
        raise ParameterError(name, f"--random '{rhs}': give every argument in % or none")
    relative = all(pct)
    if relative and dist in ("integers", "loguniform"):
        raise ParameterError(name, f"--random '{rhs}': {dist} takes absolute values, not %")
    texts = [a[:-1] if relative else a for a in inner]
    if not all(_NUMBER.match(t) for t in texts):
        raise ParameterError(name, f"--random '{rhs}': the arguments must be numbers")
    args = tuple(float(t) / (100.0 if relative else 1.0) for t in texts)
    lo, hi = args
    if dist in ("uniform", "integers", "loguniform") and hi < lo:
        raise ParameterError(name, f"--random '{rhs}': needs a <= b")
    if dist == "normal" and not hi >= 0:
        raise ParameterError(name, f"--random '{rhs}': sigma must be >= 0")
    if dist == "loguniform" and not lo > 0:
        raise ParameterError(name, f"--random '{rhs}': loguniform needs 0 < a <= b")
    if dist == "integers" and not (float(lo).is_integer() and float(hi).is_integer()):
        raise ParameterError(name, f"--random '{rhs}': integers takes integer bounds")
    return RandomAxis(name, rhs, dist, args, relative)


@dataclass(frozen=True)
class Space:
    """Grid axes crossed with ``samples`` random draws (see the module docstring).

    Attributes
    ----------
    grid : tuple of GridAxis
    random : tuple of RandomAxis
    samples : int
        Random draws (1 when there is no random axis).
    seed : int or None
        Seed of the draws (None when there is no random axis).
    draws : tuple of tuple
        ``draws[j][s]``: sample ``s`` of random axis ``j``.
    """

    grid: tuple[GridAxis, ...]
    random: tuple[RandomAxis, ...]
    samples: int
    seed: int | None
    draws: tuple[tuple[Any, ...], ...]

    @classmethod
    def build(cls, grid: Sequence[GridAxis], random: Sequence[RandomAxis], samples: int | None,
              seed: int | None, nominal: Mapping[str, Any]) -> "Space":
        """The space of these axes; ``nominal``: the file's value of each random parameter."""
        names = [a.name for a in grid] + [a.name for a in random]
        dup = sorted({n for n in names if names.count(n) > 1})
        if dup:
            raise ParameterError(dup[0], "varied by more than one --grid/--random")
        if random and not samples:
            raise ParameterError("--samples", "--random needs --samples N (N >= 1)")
        if samples and not random:
            raise ParameterError("--samples", "--samples needs at least one --random axis")
        if not grid and not random:
            raise ParameterError("--grid", "nothing to vary: give --grid and/or --random")
        draws: list[tuple[Any, ...]] = []
        if random:
            if samples is None or samples < 1:
                raise ParameterError("--samples", f"must be >= 1, got {samples}")
            rng = np.random.default_rng(seed)
            draws = [tuple(a.draw(rng, samples, nominal.get(a.name))) for a in random]
        return cls(tuple(grid), tuple(random), samples or 1, seed if random else None, tuple(draws))

    @property
    def names(self) -> tuple[str, ...]:
        """The varied parameters: grid axes, then random axes."""
        return tuple(a.name for a in self.grid) + tuple(a.name for a in self.random)

    def __len__(self) -> int:
        return math.prod(len(a.values) for a in self.grid) * self.samples

    def variants(self) -> Iterator[tuple[int, dict[str, Any]]]:
        """(index, {name: value}) of every variant, in index order."""
        i = 0
        for point in itertools.product(*(a.values for a in self.grid)):
            base = dict(zip((a.name for a in self.grid), point))
            for s in range(self.samples):
                v = dict(base)
                for a, d in zip(self.random, self.draws):
                    v[a.name] = d[s]
                yield i, v
                i += 1

    def converted(self, convert: Callable[[str, Any], Any]) -> "Space":
        """A copy whose values went through ``convert(name, value)`` (the schema's check)."""
        grid = tuple(GridAxis(a.name, a.spec, tuple(convert(a.name, v) for v in a.values)) for a in self.grid)
        draws = tuple(tuple(convert(a.name, v) for v in d) for a, d in zip(self.random, self.draws))
        return Space(grid, self.random, self.samples, self.seed, draws)

    def describe(self) -> dict[str, Any]:
        """JSON-able: what :meth:`from_description` rebuilds the same variants from."""
        return {"grid": [{"name": a.name, "spec": a.spec, "values": list(a.values)} for a in self.grid],
                "random": [{"name": a.name, "spec": a.spec} for a in self.random],
                "samples": self.samples if self.random else None, "seed": self.seed}
