"""Segment queries per second, with and without the broad phase, on bundled maps.

    python benchmarks/geometry.py [--seconds 1.0]

Segments are random, from uniformly drawn points inside the boundary, at two lengths: 0.6 m
(the planner's connect step) and 5 m (a shortcut). "single" calls ``segment_free`` once per
segment (the planner's worst case); "batch" hands 1,000 segments to ``segments_free`` at once.
Maps: the bundled forest and city, and a 5,000-block city made on the spot by
``scripts/make_city.py`` (64 x 64 lots), to show that the cost does not grow with block count.
"""

from __future__ import annotations

import argparse
import importlib.util
import time
from functools import partial
from pathlib import Path

import numpy as np

from qnav_core.base.resources import maps_dir
from qnav_core.world.maps import parse_text, read_map
from qnav_core.world.space import World


def random_segments(world: World, length: float, n: int, rng) -> tuple[np.ndarray, np.ndarray]:
    a = rng.uniform(world.bound_lo, world.bound_hi, size=(n, 3))
    d = rng.normal(size=(n, 3))
    b = a + length * d / np.linalg.norm(d, axis=1, keepdims=True)
    return a, np.clip(b, world.bound_lo + 1e-6, world.bound_hi - 1e-6)


def query(world: World, mode: str, a: np.ndarray, b: np.ndarray) -> None:
    """One measured job: 200 single-segment calls, or one batch call over all segments."""
    if mode == "single":
        for p, q in zip(a[:200], b[:200]):
            world.segment_free(p, q)
    else:
        world.segments_free(a, b)


def rate(fn, n_items: int, seconds: float) -> float:
    """Items per second, repeating ``fn`` (which handles ``n_items``) for about ``seconds``."""
    fn()  # warm up caches
    count, start = 0, time.perf_counter()
    while (elapsed := time.perf_counter() - start) < seconds:
        fn()
        count += n_items
    return count / elapsed


def big_city():
    spec = importlib.util.spec_from_file_location(
        "make_city", Path(__file__).resolve().parent.parent / "scripts" / "make_city.py"
    )
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return parse_text(module.make_city(seed=7, lots=64), "city 64x64")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=1.0, help="time per measurement")
    args = parser.parse_args()
    rng = np.random.default_rng(0)
    print(f"{'map':<10} {'blocks':>6} {'length':>6} {'mode':<7} {'broad phase /s':>15}"
          f" {'all pairs /s':>13} {'speed-up':>8} {'boxes/query':>11}")
    maps = {name: read_map(maps_dir() / f"{name}.txt") for name in ("forest", "city")}
    maps["city-5k"] = big_city()
    for name, m in maps.items():
        fast, slow = World(m), World(m, broad_phase=False)
        for length in (0.6, 5.0):
            a, b = random_segments(fast, length, 1000, rng)
            assert np.array_equal(fast.segments_free(a, b), slow.segments_free(a, b))
            touched = np.mean([len(fast.segment_candidates(p, q)) for p, q in zip(a[:200], b[:200])])
            for mode in ("single", "batch"):
                n = 200 if mode == "single" else len(a)
                r_fast = rate(partial(query, fast, mode, a, b), n, args.seconds)
                r_slow = rate(partial(query, slow, mode, a, b), n, args.seconds)
                print(f"{name:<10} {m.n_blocks:>6} {length:>6.1f} {mode:<7} {r_fast:>15,.0f}"
                      f" {r_slow:>13,.0f} {r_fast / r_slow:>7.1f}x {touched:>11.1f}")


if __name__ == "__main__":
    main()
