"""A short, independent numpy QPSO (Sun et al.; the paper's eq 31-32, λ linear 1.0 -> 0.5, or
eq 33 for IQPSO) used by the tests and by benches/swarm_compare.py as a baseline.

It follows the same algorithm as fbswarm's Rust QPSO but none of its code or random streams:
whole-population numpy draws from ``numpy.random.default_rng(seed)``, clip to the box.
"""

from __future__ import annotations

from typing import Callable

import numpy as np


def lam_eq33(t: float, n: int, w: float, a: float = 1.0, b: float = 0.5) -> float:
    """Eq 33 as printed."""
    if t <= w * n:
        return a - (a - b) * t**3 / (w * n**3)
    return b + (a - b) * (n - t) ** 3 / ((1 - w) * n**3)


def qpso(
    f: Callable[[np.ndarray], np.ndarray],
    lo: np.ndarray,
    hi: np.ndarray,
    popsize: int = 30,
    maxiter: int = 100,
    seed: int = 0,
    init: str = "uniform",
    iqpso_w: float | None = None,
) -> tuple[float, np.ndarray]:
    """Minimise the row-wise ``f`` ((M, D) -> (M,)) over [lo, hi]; returns (best, history).

    ``iqpso_w`` switches λ from linear to eq 33 with that w.
    """
    rng = np.random.default_rng(seed)
    lo = np.asarray(lo, float)
    hi = np.asarray(hi, float)
    d = lo.size
    if init == "paper":
        x = np.clip(rng.standard_normal((popsize, d)), lo, hi)
    else:
        x = lo + (hi - lo) * rng.random((popsize, d))
    fx = f(x)
    fx = np.where(np.isfinite(fx), fx, np.inf)
    pbest, fp = x.copy(), fx.copy()
    g = int(np.argmin(fp))
    hist = [fp[g]]
    for t in range(1, maxiter + 1):
        lam = 1.0 - 0.5 * t / maxiter if iqpso_w is None else lam_eq33(t, maxiter, iqpso_w)
        c = pbest.mean(axis=0)
        phi = rng.random((popsize, d))
        u = 1.0 - rng.random((popsize, d))
        sign = np.where(rng.random((popsize, d)) < 0.5, 1.0, -1.0)
        p = phi * pbest + (1.0 - phi) * pbest[g]
        x = np.clip(p + sign * lam * np.abs(c - x) * np.log(1.0 / u), lo, hi)
        fx = f(x)
        fx = np.where(np.isfinite(fx), fx, np.inf)
        better = fx < fp
        pbest[better] = x[better]
        fp[better] = fx[better]
        g = int(np.argmin(fp))
        hist.append(fp[g])
    return float(fp[g]), np.asarray(hist)


def sphere(x: np.ndarray) -> np.ndarray:
    return np.sum(x * x, axis=-1)


def rastrigin(x: np.ndarray) -> np.ndarray:
    return np.sum(x * x - 10.0 * np.cos(2.0 * np.pi * x) + 10.0, axis=-1)


def griewank(x: np.ndarray) -> np.ndarray:
    i = np.sqrt(np.arange(1, x.shape[-1] + 1))
    return np.sum(x * x, axis=-1) / 4000.0 - np.prod(np.cos(x / i), axis=-1) + 1.0


def schwefel222(x: np.ndarray) -> np.ndarray:
    a = np.abs(x)
    return np.sum(a, axis=-1) + np.prod(a, axis=-1)


FUNCTIONS = {"sphere": sphere, "rastrigin": rastrigin, "griewank": griewank, "schwefel222": schwefel222}
