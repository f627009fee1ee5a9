#!/usr/bin/env python3
"""The paper's STPR pipeline in CPython, for stpr-bench's side-by-side timing.

As the paper describes it: each generated predicate is exec'd; K points per
constraint are drawn by rejection sampling inside its bounding box; the constraint
points and the static objects' point cloud go into one scipy cKDTree; A* (heapq,
8-connected grid at the scenario's resolution, Euclidean heuristic) keeps only nodes
with no point within the robot radius. No sandbox, no certificate.

Input: a JSON file (argv[1]) written by stpr-bench. Output: one JSON object on stdout
with the outcome, the path length and seconds per stage.
"""

import heapq
import json
import math
import random
import sys
import time

import numpy as np
from scipy.spatial import cKDTree


def sample(pred, bbox, k, rng, tries_per_point=200):
    xmin, xmax, ymin, ymax, zmin, zmax = bbox
    pts = []
    for _ in range(k * tries_per_point):
        if len(pts) >= k:
            break
        x = rng.uniform(xmin, xmax)
        y = rng.uniform(ymin, ymax)
        z = rng.uniform(zmin, zmax)
        if pred(x, y, z):
            pts.append((x, y, z))
    return pts


def astar(start, goal, res, bounds, tol, free):
    (x0, x1, y0, y1) = bounds
    sx, sy = start
    # The lattice runs through the start.
    def node_xy(i, j):
        return sx + i * res, sy + j * res

    imin = math.floor((x0 - sx) / res)
    imax = math.ceil((x1 - sx) / res)
    jmin = math.floor((y0 - sy) / res)
    jmax = math.ceil((y1 - sy) / res)
    gx, gy = goal
    h = lambda i, j: math.hypot(sx + i * res - gx, sy + j * res - gy)
    start_n = (0, 0)
    if not free(sx, sy):
        return None, 0
    g = {start_n: 0.0}
    parent = {}
    openl = [(h(0, 0), 0.0, start_n)]
    closed = set()
    expansions = 0
    steps = [(1, 0), (-1, 0), (0, 1), (0, -1), (1, 1), (1, -1), (-1, 1), (-1, -1)]
    valid = {}
    while openl:
        _, gc, n = heapq.heappop(openl)
        if n in closed:
            continue
        closed.add(n)
        expansions += 1
        x, y = node_xy(*n)
        if math.hypot(x - gx, y - gy) <= tol:
            path = [n]
            while path[-1] in parent:
                path.append(parent[path[-1]])
            path.reverse()
            return [node_xy(*p) for p in path], expansions
        for di, dj in steps:
            m = (n[0] + di, n[1] + dj)
            if not (imin <= m[0] <= imax and jmin <= m[1] <= jmax) or m in closed:
                continue
            if m not in valid:
                mx, my = node_xy(*m)
                valid[m] = free(mx, my)
            if not valid[m]:
                continue
            ng = gc + res * math.hypot(di, dj)
            if ng < g.get(m, math.inf):
                g[m] = ng
                parent[m] = n
                heapq.heappush(openl, (ng + h(*m), ng, m))
    return None, expansions


def main():
    cfg = json.load(open(sys.argv[1]))
    t0 = time.perf_counter()
    rng = random.Random(cfg.get("seed", 0))
    points = []
    for p in cfg["predicates"]:
        env = {}
        exec(p["source"], env)
        pred = env["is_in_constraints_" + p["object"]]
        points.extend(sample(pred, p["bbox"], cfg["k"], rng))
    t1 = time.perf_counter()
    cloud = np.array(points + [tuple(q) for q in cfg["static_points"]], dtype=float)
    tree = cKDTree(cloud)
    r = cfg["radius"]
    z = cfg["height"]

    def free(x, y):
        return not tree.query_ball_point((x, y, z), r, return_length=True)

    path, expansions = astar(
        cfg["start"][:2], cfg["goal"][:2], cfg["resolution"], cfg["bounds"], cfg["goal_tolerance"], free
    )
    t2 = time.perf_counter()
    length = None
    if path:
        length = sum(math.hypot(b[0] - a[0], b[1] - a[1]) for a, b in zip(path, path[1:]))
    json.dump(
        {
            "status": "found" if path else "infeasible",
            "length": length,
            "points": len(points),
            "static_points": len(cfg["static_points"]),
            "expansions": expansions,
            "sampling": t1 - t0,
            "planning": t2 - t1,
            "total": t2 - t0,
        },
        sys.stdout,
    )


if __name__ == "__main__":
    main()
