#!/usr/bin/env python3
"""The paper's FOV-greedy hunt in numpy: the reference foxhunt's speed is measured against.

The same model as foxhunt's `sim table --preset paper --rows fov-greedy` (README, "Conventions"):

- a 200 m square area of 5 m cells (40 x 40), row-major, rows south to north, the belief uniform;
- the transmitter uniform over the area; the UAV at the centre heading north;
- FOV cones, alpha = 120 deg, mu = 0.1: a cell is in the front cone when both of its dot products with
  the cone-edge normals are >= 0, in the rear cone when both are <= 0 (edges inclusive, front first),
  decided at the cell centre; P(front louder) is 1 - mu, mu or 0.5;
- the first observation at the start pose, every observation one period (1 s at 1 Hz);
- Bayes' rule with a floor of 1e-200 per cell; localized when the max-norm reaches 0.5, the time then
  the number of observations; a hunt whose next observation would end after 2000 s stops, capped;
- greedy over the paper's 24 actions (8 directions clockwise from north at 5 m/s x yaw rates -10, 0,
  +10 deg/s, in that order) maximising the mutual information of the next observation, ties to the
  first; no clamping to the area. If no action would tell anything (every gain under 1e-9 nats), it
  heads for the most probable cell, as foxhunt does.

It has its own random streams (numpy's default_rng), so it agrees with foxhunt statistically, trial
set against trial set, never trial by trial. Usage:

    fov_greedy.py [--trials 400] [--seed 1] [--format text|json]
"""

import argparse
import json
import math
import sys
import time

import numpy as np

AREA_M = 200.0
CELL_M = 5.0
CONE_WIDTH_DEG = 120.0
MISTAKE_RATE = 0.1
RATE_HZ = 1.0
SPEED_MPS = 5.0
DIRECTIONS = 8
YAW_RATES_DEG_S = (-10.0, 0.0, 10.0)
THRESHOLD = 0.5
MAX_TIME_S = 2000.0
MASS_FLOOR = 1e-200
# Below this no candidate's observation is informative (foxhunt's NO_INFORMATION_NATS).
NO_INFORMATION_NATS = 1e-9
# At most this many trials, so a typo cannot start a run of days.
MAX_TRIALS = 10_000_000

N_SIDE = round(AREA_M / CELL_M)
DT_S = 1.0 / RATE_HZ


def binary_entropy_nats(p):
    """Entropy of Bernoulli(p) in nats, elementwise, with 0 log 0 = 0."""
    p = np.asarray(p, dtype=float)
    q = 1.0 - p
    with np.errstate(divide="ignore", invalid="ignore"):
        h = -np.where(p > 0, p * np.log(p), 0.0) - np.where(q > 0, q * np.log(q), 0.0)
    return h


def unit(heading_deg):
    """Unit vectors (north, east) along headings in degrees east of north."""
    rad = np.radians(heading_deg)
    return np.cos(rad), np.sin(rad)


def wrap_360(deg):
    return np.mod(deg, 360.0)


class Model:
    """The grid, the action set and the sensor, shared by every trial."""

    def __init__(self):
        centres = (np.arange(N_SIDE) + 0.5) * CELL_M
        # Flattened row-major: cell index = row * N_SIDE + col.
        self.north_m = np.repeat(centres, N_SIDE)
        self.east_m = np.tile(centres, N_SIDE)
        vn, ve = unit(np.arange(DIRECTIONS) * 360.0 / DIRECTIONS)
        # Actions in foxhunt's order: direction-major, yaw rates ascending within a direction.
        self.vel_north = np.repeat(vn * SPEED_MPS, len(YAW_RATES_DEG_S))
        self.vel_east = np.repeat(ve * SPEED_MPS, len(YAW_RATES_DEG_S))
        self.yaw_rate = np.tile(np.array(YAW_RATES_DEG_S), DIRECTIONS)
        self.mu = MISTAKE_RATE
        self.h_mu = float(binary_entropy_nats(self.mu))
        # The edge offsets of every candidate action over every cell, written in place each step:
        # allocated anew, these 300 kB arrays make glibc give their pages back and fault them in again
        # every step (a third of the run in the kernel), which is no part of the model's cost.
        shape = (len(self.yaw_rate), len(self.north_m))
        self.offsets = (np.empty(shape), np.empty(shape))

    def cone_masks(self, pos_n, pos_e, heading_deg, pts_n, pts_e, out=(None, None)):
        """Front and rear masks, poses x points, of points (1-D arrays) seen from poses (1-D arrays).
        A point's offset from a cone-edge line is n.(p - x) = n.p - n.x: one matrix product over all
        poses and points, less a constant per pose. `out`: two poses x points arrays for the offsets."""
        half = 0.5 * CONE_WIDTH_DEG
        n1 = np.stack(unit(heading_deg + half - 90.0), axis=1)  # poses x (north, east)
        n2 = np.stack(unit(heading_deg - half + 90.0), axis=1)
        pos = np.stack([pos_n, pos_e])  # 2 x poses
        pts = np.stack([pts_n, pts_e])  # 2 x points
        s1 = np.matmul(n1, pts, out=out[0])
        s1 -= np.sum(n1 * pos.T, axis=1, keepdims=True)
        s2 = np.matmul(n2, pts, out=out[1])
        s2 -= np.sum(n2 * pos.T, axis=1, keepdims=True)
        front = (s1 >= 0.0) & (s2 >= 0.0)
        rear = (s1 <= 0.0) & (s2 <= 0.0) & ~front
        return front, rear

    def information_nats(self, pos_n, pos_e, heading_deg, mass):
        """Mutual information of the next observation from each of the poses (1-D arrays), nats."""
        # The candidates of a step (one pose per action) go through the preallocated buffers.
        out = self.offsets if len(pos_n) == len(self.yaw_rate) else (None, None)
        front, rear = self.cone_masks(pos_n, pos_e, heading_deg, self.north_m, self.east_m, out=out)
        f = front @ mass
        r = rear @ mass
        between = np.maximum(1.0 - f - r, 0.0)
        mu = self.mu
        p_one = (1.0 - mu) * f + mu * r + 0.5 * between
        h_given_theta = (f + r) * self.h_mu + between * math.log(2.0)
        return np.maximum(binary_entropy_nats(p_one) - h_given_theta, 0.0)

    def likelihood(self, pos_n, pos_e, heading_deg, front_louder):
        """Likelihood of the bit for every cell, from one pose."""
        pose = np.array([pos_n]), np.array([pos_e]), np.array([heading_deg])
        front, rear = self.cone_masks(*pose, self.north_m, self.east_m)
        mu = self.mu
        l_front, l_rear = (1.0 - mu, mu) if front_louder else (mu, 1.0 - mu)
        return np.where(front[0], l_front, np.where(rear[0], l_rear, 0.5))

    def sample(self, pos_n, pos_e, heading_deg, target_n, target_e, rng):
        """The bit the world gives for a transmitter at the target, from one pose."""
        pose = np.array([pos_n]), np.array([pos_e]), np.array([heading_deg])
        front, rear = self.cone_masks(*pose, np.array([target_n]), np.array([target_e]))
        p = 1.0 - self.mu if front[0, 0] else (self.mu if rear[0, 0] else 0.5)
        return rng.random() < p

    def choose(self, pos_n, pos_e, heading_deg, mass):
        """Index of the greedy action from this pose."""
        next_n = pos_n + self.vel_north * DT_S
        next_e = pos_e + self.vel_east * DT_S
        next_h = wrap_360(heading_deg + self.yaw_rate * DT_S)
        gains = self.information_nats(next_n, next_e, next_h, mass)
        if np.all(gains < NO_INFORMATION_NATS):
            best = int(np.argmax(mass))
            goal_n = self.north_m[best] - pos_n
            goal_e = self.east_m[best] - pos_e
            score = (self.vel_north * goal_n + self.vel_east * goal_e) / SPEED_MPS
            return int(np.argmax(score - 1e-6 * np.abs(self.yaw_rate)))
        return int(np.argmax(gains))  # the first on ties

    def cell_of(self, north_m, east_m):
        row = min(int(north_m // CELL_M), N_SIDE - 1)
        col = min(int(east_m // CELL_M), N_SIDE - 1)
        return row * N_SIDE + col


def run_trial(model, rng):
    """One hunt: (time s, capped, hit: the transmitter is in the most probable cell at the end)."""
    target_n = rng.uniform(0.0, AREA_M)
    target_e = rng.uniform(0.0, AREA_M)
    mass = np.full(N_SIDE * N_SIDE, 1.0 / (N_SIDE * N_SIDE))
    pos_n, pos_e, heading = 0.5 * AREA_M, 0.5 * AREA_M, 0.0
    observations = 0
    while True:
        observations += 1
        t_s = observations * DT_S
        z = model.sample(pos_n, pos_e, heading, target_n, target_e, rng)
        mass *= model.likelihood(pos_n, pos_e, heading, z)
        mass /= mass.sum()
        np.maximum(mass, MASS_FLOOR, out=mass)
        best = int(np.argmax(mass))
        if mass[best] >= THRESHOLD:
            return t_s, False, best == model.cell_of(target_n, target_e)
        if t_s + DT_S > MAX_TIME_S + 1e-9:
            return t_s, True, best == model.cell_of(target_n, target_e)
        a = model.choose(pos_n, pos_e, heading, mass)
        pos_n += model.vel_north[a] * DT_S
        pos_e += model.vel_east[a] * DT_S
        heading = float(wrap_360(heading + model.yaw_rate[a] * DT_S))


def summarise(times_s, capped, hits):
    """foxhunt's statistics: mean, standard error (sample sd / sqrt n), median (mean of the two
    middle values), nearest-rank 95th percentile, the fraction of hunts whose transmitter is in the
    most probable cell at the end; None where the trials cannot say (no trials, or one for the
    standard error)."""
    x = np.sort(np.asarray(times_s, dtype=float))
    n = len(x)
    out = {"trials": n, "mean_s": None, "stderr_s": None, "median_s": None, "p95_s": None,
           "hit_rate": None}
    if n:
        out["mean_s"] = float(x.mean())
        out["median_s"] = float(np.median(x))
        out["p95_s"] = float(x[min(max(math.ceil(0.95 * n), 1), n) - 1])
        out["hit_rate"] = float(np.mean(hits))
    if n >= 2:
        out["stderr_s"] = float(x.std(ddof=1) / math.sqrt(n))
    out["capped"] = int(np.sum(capped))
    return out


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--trials", type=int, default=400, help="hunts to run [400]")
    parser.add_argument("--seed", type=int, default=1, help="seed of numpy's default_rng [1]")
    parser.add_argument("--format", choices=("text", "json"), default="text")
    args = parser.parse_args(argv)
    if not 0 <= args.trials <= MAX_TRIALS:
        parser.error(f"--trials: expected 0 to {MAX_TRIALS}, got {args.trials}")
    if args.seed < 0:
        parser.error(f"--seed: expected a non-negative integer, got {args.seed}")

    model = Model()
    rng = np.random.default_rng(args.seed)
    started = time.perf_counter()
    results = [run_trial(model, rng) for _ in range(args.trials)]
    wall_s = time.perf_counter() - started
    times_s = [r[0] for r in results]
    stats = summarise(times_s, [r[1] for r in results], [r[2] for r in results])
    stats.update({"seed": args.seed, "wall_s": wall_s, "numpy": np.__version__})

    if args.format == "json":
        json.dump(stats, sys.stdout)
        print()
    elif stats["trials"] == 0:
        print(f"numpy FOV greedy: 0 trials, wall {wall_s:.2f} s")
    else:
        se = "n/a" if stats["stderr_s"] is None else f"{stats['stderr_s']:.2f}"
        print(
            f"numpy FOV greedy: {stats['trials']} trials, mean {stats['mean_s']:.2f} ± {se} s, "
            f"median {stats['median_s']:g}, p95 {stats['p95_s']:g}, capped {stats['capped']}, "
            f"hit rate {stats['hit_rate']:.3f}, wall {wall_s:.2f} s"
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
