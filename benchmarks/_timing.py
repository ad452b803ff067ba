"""Shared helpers of the benchmark scripts (imported as a sibling module when a script runs)."""

from __future__ import annotations

import statistics
import timeit

import numpy as np


def per_call_us(fn, number: int, repeat: int) -> float:
    """Median over ``repeat`` runs of ``timeit`` with ``number`` calls, in microseconds per call (after a warm-up)."""
    fn()  # warm up (compilation, caches)
    return statistics.median(timeit.repeat(fn, number=number, repeat=repeat)) / number * 1e6


def random_state(vehicle, seed: int = 0):
    """A random position state (unit quaternion, joint angles within ±0.5 rad) and its generator."""
    rng = np.random.default_rng(seed)
    eta = rng.normal(size=4)
    eta /= np.linalg.norm(eta)
    p = np.concatenate([rng.normal(size=3), eta, rng.uniform(-0.5, 0.5, vehicle.n_joints)])
    return p, rng
