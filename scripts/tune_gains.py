"""Re-derive the cascaded PID's gains the way the original work tuned them, reproducibly.

    python scripts/tune_gains.py [--vehicle crazyflie] [--evaluations 120] --out gains.toml

Stage 1 (hover): the position and velocity loops, on 1 m steps in x, y and z from hover:
minimise the settling time plus a penalty on overshoot above 5 %.
Stage 2 (helix): every loop, on the bundled helix (radius 1 m, pitch 0.5 m, 3 turns, 1 m/s from
hover): minimise the RMS position error, plus the step penalties of stage 1, plus a penalty on
saturation (steps of the acceleration/tilt/rate/mixer limits).
Both stages are Nelder-Mead (scipy) over the logarithms of the gains, so they stay positive.
Deterministic: no noise, no wind. The Crazyflie is the default vehicle: its parameters are
measured, and its slower motors (72 ms) make gains that also suit the Tello (the gains are
normalised by mass and inertia).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np
from scipy.optimize import minimize

from qnav_core.flight.control import Gains
from qnav_core.flight.simulate import simulate
from qnav_core.trajectory.analytic import Helix, Setpoint
from qnav_core.vehicles import load_vehicle, vehicle_names

HOVER_GAINS = ("pos_p_xy", "pos_p_z", "vel_p_xy", "vel_p_z")
ALL_GAINS = HOVER_GAINS + ("vel_i", "att_p_xy", "att_p_z", "rate_p_xy", "rate_p_z")


def step_penalty(vehicle, gains: Gains) -> float:
    """Settling time (5 % band) plus overshoot above 5 %, summed over 1 m steps in x, y, z."""
    total = 0.0
    for axis in range(3):
        target = np.array([0.0, 0.0, 1.0])
        target[axis] += 1.0
        log = simulate(Setpoint(position=tuple(target), duration=4.0, start=(0, 0, 1)),
                       vehicle, gains, hold_s=100, timeout_s=4.0)
        response = log.pos[:, axis] - (1.0 if axis == 2 else 0.0)
        outside = np.flatnonzero(np.abs(response - 1.0) > 0.05)
        settle = log.t[outside[-1]] if outside.size else 0.0
        total += settle + 20.0 * max(0.0, response.max() - 1.05)
    return total


def helix_penalty(vehicle, gains: Gains) -> float:
    log = simulate(Helix(), vehicle, gains, hold_s=0.5)
    rms = float(np.sqrt(np.mean(log.tracking_error**2)))
    saturated = sum(log.saturation[k] for k in ("accel", "tilt", "rate", "mixer_yaw", "mixer_thrust"))
    return 100.0 * rms + 0.01 * saturated + (0.0 if log.held else 10.0)


def tune(vehicle, start: Gains, names: tuple[str, ...], objective, evaluations: int) -> Gains:
    x0 = np.log([getattr(start, n) for n in names])
    best = {"value": np.inf, "x": x0}

    def cost(x: np.ndarray) -> float:
        gains = start.with_(**{n: float(v) for n, v in zip(names, np.exp(x))})
        try:
            value = objective(vehicle, gains)
        except (ValueError, ZeroDivisionError, OverflowError):
            value = 1e6  # an unstable candidate
        if not np.isfinite(value):
            value = 1e6
        if value < best["value"]:
            best.update(value=value, x=x)
            print(f"  {value:9.4f}  " + " ".join(f"{n}={v:.3g}" for n, v in zip(names, np.exp(x))),
                  flush=True)
        return value

    minimize(cost, x0, method="Nelder-Mead",
             options={"maxfev": evaluations, "xatol": 1e-3, "fatol": 1e-4, "initial_simplex": None})
    return start.with_(**{n: round(float(v), 4) for n, v in zip(names, np.exp(best["x"]))})


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--vehicle", choices=vehicle_names(), default="crazyflie")
    parser.add_argument("--evaluations", type=int, default=120, help="simulations per stage")
    parser.add_argument("--out", type=Path, required=True, help="gains file to write (TOML)")
    parser.add_argument("--force", action="store_true", help="replace --out if it exists")
    args = parser.parse_args(argv)
    if args.out.exists() and not args.force:
        print(f"error: {args.out} exists; pass --force to replace it", file=sys.stderr)
        return 2
    vehicle = load_vehicle(args.vehicle)
    gains = Gains()
    print("stage 1: hover steps")
    gains = tune(vehicle, gains, HOVER_GAINS, step_penalty, args.evaluations)
    print("stage 2: helix")
    gains = tune(vehicle, gains, ALL_GAINS,
                 lambda v, g: helix_penalty(v, g) + step_penalty(v, g), args.evaluations)
    header = (f"# Tuned gains of the cascaded PID (normalised: see cascade.py), by\n"
              f"# scripts/tune_gains.py --vehicle {args.vehicle} --evaluations {args.evaluations}\n")
    args.out.write_text(header + gains.to_toml())
    log = simulate(Helix(), vehicle, gains, hold_s=0.5)
    print(f"helix RMS {np.sqrt(np.mean(log.tracking_error**2)) * 100:.2f} cm,"
          f" step penalty {step_penalty(vehicle, gains):.3f}; wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
