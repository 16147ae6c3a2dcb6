"""Seeded generator of site-scale worlds: a bounded field with random boxes, some of them walkable.

    python benchmarks/site_world.py --seed 3 [--size 50 50 10] [--boxes 100] [--walkable 0.3] > site.yaml

Boxes are axis-aligned; obstacles are 0.5-6 m tall, walkable boxes (platforms) 0.4-2.5 m tall with
tops of at least 2.5 m x 2.5 m.  The start stands on the ground near the lower corner, the goal on a
platform top near the opposite corner, so every plan needs walking and flight.  The same seed gives
the same world (a numpy Generator), on any machine.
"""

from __future__ import annotations

import argparse
import sys

import numpy as np
import yaml

KEEP_CLEAR_M = 2.5  # no box within this distance (xy) of the start


def site_world(
    seed: int,
    size_m: tuple[float, float, float] = (50.0, 50.0, 10.0),
    n_boxes: int = 100,
    walkable_fraction: float = 0.3,
    planner: dict | None = None,
) -> dict:
    """An experiment mapping (world, start, goal, planner) for ``mmplan.config.experiment_from_dict``."""
    rng = np.random.default_rng(seed)
    sx, sy, sz = size_m
    start = np.array([2.0, 2.0, 0.0])
    n_walk = int(round(walkable_fraction * n_boxes))
    boxes = []
    # the goal platform first: near the far corner, so the query crosses the site
    goal_xy = np.array([sx - 5.0, sy - 5.0])
    boxes.append({"name": "goal platform", "center": [float(goal_xy[0]), float(goal_xy[1]), 0.75], "size": [4.0, 4.0, 1.5], "walkable": True})
    while len(boxes) < n_boxes:
        walkable = sum(b["walkable"] for b in boxes) < n_walk
        if walkable:
            w, d, h = rng.uniform(2.5, 8.0), rng.uniform(2.5, 8.0), rng.uniform(0.4, 2.5)
        else:
            w, d, h = rng.uniform(0.5, 5.0), rng.uniform(0.5, 5.0), rng.uniform(0.5, min(6.0, sz - 2.0))
        cx, cy = rng.uniform(w / 2, sx - w / 2), rng.uniform(d / 2, sy - d / 2)
        # keep the start's neighbourhood and the goal platform free
        if abs(cx - start[0]) < w / 2 + KEEP_CLEAR_M and abs(cy - start[1]) < d / 2 + KEEP_CLEAR_M:
            continue
        if abs(cx - goal_xy[0]) < w / 2 + 3.0 and abs(cy - goal_xy[1]) < d / 2 + 3.0:
            continue
        boxes.append({"center": [round(float(cx), 3), round(float(cy), 3), round(h / 2, 3)], "size": [round(float(w), 3), round(float(d), 3), round(float(h), 3)], "walkable": walkable})
    exp = {
        "name": f"site_{int(sx)}x{int(sy)}x{int(sz)}_{n_boxes}boxes_seed{seed}",
        "world": {"bounds": {"min": [0.0, 0.0, 0.0], "max": [float(sx), float(sy), float(sz)]}, "boxes": boxes},
        "start": {"position": [float(v) for v in start], "mode": "walk"},
        "goal": {"position": [float(goal_xy[0]), float(goal_xy[1]), 1.5], "mode": "walk"},
    }
    if planner:
        exp["planner"] = dict(planner)
    return exp


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--size", type=float, nargs=3, default=(50.0, 50.0, 10.0), metavar=("X", "Y", "Z"))
    parser.add_argument("--boxes", type=int, default=100)
    parser.add_argument("--walkable", type=float, default=0.3)
    args = parser.parse_args()
    yaml.safe_dump(site_world(args.seed, tuple(args.size), args.boxes, args.walkable), sys.stdout, sort_keys=False)
    return 0


if __name__ == "__main__":
    sys.exit(main())
