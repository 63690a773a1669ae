"""Generate the city map: a street grid of buildings, deterministic from a seed.

    python scripts/make_city.py --seed 7 --lots 32 --out maps/city.txt

Each lot holds a building of random footprint and height (a log-normal skyline, a few towers);
about a fifth of the buildings carry a second, narrower tower block on top, so 32 x 32 lots give
well over 1,000 blocks. Streets are at least 1 m wide; start and goal sit at opposite corners,
at street level.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

PITCH_M = 5.0
"""Lot spacing: a building of up to 4 m plus a street of at least 1 m."""
STREET_OFFSET_M = 2.0
"""Street width between the boundary and the first row of lots."""
CEILING_M = 40.0


def make_city(seed: int, lots: int) -> str:
    rng = np.random.default_rng(seed)
    size = STREET_OFFSET_M * 2 + PITCH_M * (lots - 1) + 4.0
    lines = [
        f"# qnav city: {lots} x {lots} lots, seed {seed} (scripts/make_city.py)",
        f"boundary 0 0 0 {size:g} {size:g} {CEILING_M:g}",
    ]
    for i in range(lots):
        for j in range(lots):
            width, depth = rng.uniform(2.5, 4.0, size=2)
            height = float(np.clip(rng.lognormal(np.log(8.0), 0.6), 2.0, CEILING_M - 6.0))
            x0 = STREET_OFFSET_M + PITCH_M * i + rng.uniform(0.0, 4.0 - width)
            y0 = STREET_OFFSET_M + PITCH_M * j + rng.uniform(0.0, 4.0 - depth)
            grey = int(rng.integers(90, 200))
            lines.append(
                f"block {x0:.2f} {y0:.2f} 0 {x0 + width:.2f} {y0 + depth:.2f} {height:.2f}"
                f" {grey} {grey} {min(grey + 20, 255)}"
            )
            if rng.random() < 0.2:
                tower = float(min(height + rng.uniform(2.0, 5.0), CEILING_M - 2.0))
                inset = min(width, depth) * 0.25
                lines.append(
                    f"block {x0 + inset:.2f} {y0 + inset:.2f} {height:.2f}"
                    f" {x0 + width - inset:.2f} {y0 + depth - inset:.2f} {tower:.2f}"
                    f" {grey - 40} {grey - 40} {grey - 20}"
                )
    lines.append("start 1 1 2")
    lines.append(f"goal {size - 1:g} {size - 1:g} 2")
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seed", type=int, default=7)
    parser.add_argument("--lots", type=int, default=32, help="lots per side (default 32)")
    parser.add_argument("--out", type=Path, required=True, help="map file to write")
    parser.add_argument("--force", action="store_true", help="replace an existing file")
    args = parser.parse_args(argv)
    if args.lots < 1:
        parser.error("--lots must be at least 1")
    if args.out.exists() and not args.force:
        print(f"error: {args.out} exists; pass --force to replace it", file=sys.stderr)
        return 2
    args.out.write_text(make_city(args.seed, args.lots))
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
