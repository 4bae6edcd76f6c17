"""Floor plans of simulated locations and delivery routes through them.

A floor plan is a corridor graph in the floor frame F (metres, z up): nodes on a regular grid of
`nx × ny` junctions spaced `spacing_m = (sx, sy)` apart — office floors and malls repeat the same
corridor module, which is what makes place recognition confuse one junction with its twin — with
some corridors walled off (dead ends, rooms) and, optionally, an open hall crossed diagonally.
Every plan stays connected (a random spanning tree is always kept).

Routes are walks on the graph that prefer corridors visited least (so a mapping session covers the
floor) and rarely turn back, truncated to an exact target length.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from app.scoring.types import FloatArray, IntArray


@dataclass(frozen=True)
class FloorPlanShape:
    """Parameters of a location's floor plan."""

    nx: int
    ny: int
    spacing_m: tuple[float, float]
    keep_extra_edges: float = 0.6  # fraction of non-spanning-tree corridors that stay open (loops)
    hall: bool = False  # one grid cell is an open hall, crossed by its diagonals


@dataclass(frozen=True, eq=False)
class FloorPlan:
    """Corridor graph: `nodes` (M, 2) positions in F; `edges` (E, 2) node indices (i < j)."""

    nodes: FloatArray
    edges: IntArray
    spacing_m: tuple[float, float]

    @property
    def total_length_m(self) -> float:
        d = self.nodes[self.edges[:, 1]] - self.nodes[self.edges[:, 0]]
        return float(np.linalg.norm(d, axis=1).sum())

    def neighbours(self) -> list[list[tuple[int, int]]]:
        """Per node: (neighbour node, edge index) pairs, in a fixed order."""
        result: list[list[tuple[int, int]]] = [[] for _ in range(len(self.nodes))]
        for e, (i, j) in enumerate(self.edges.tolist()):
            result[i].append((j, e))
            result[j].append((i, e))
        return result


def build_floor_plan(shape: FloorPlanShape, rng: np.random.Generator) -> FloorPlan:
    """A connected corridor grid with some corridors walled off (deterministic for `rng`)."""
    nx, ny = shape.nx, shape.ny
    sx, sy = shape.spacing_m
    ix, iy = np.meshgrid(np.arange(nx), np.arange(ny), indexing="ij")
    index = (ix * ny + iy).ravel()
    # Junctions are not perfectly regular: corridors are offset by up to 10 % of the module.
    jitter_x = rng.uniform(-0.1, 0.1, nx) * sx
    jitter_y = rng.uniform(-0.1, 0.1, ny) * sy
    nodes = np.stack([ix.ravel() * sx + jitter_x[ix.ravel()], iy.ravel() * sy + jitter_y[iy.ravel()]], axis=1)
    horizontal = [(index[k], index[k] + ny) for k in range(len(index)) if ix.ravel()[k] < nx - 1]
    vertical = [(index[k], index[k] + 1) for k in range(len(index)) if iy.ravel()[k] < ny - 1]
    candidates = horizontal + vertical
    order = rng.permutation(len(candidates))
    # Kruskal with random order: a random spanning tree keeps the floor connected.
    parent = list(range(len(nodes)))

    def find(a: int) -> int:
        while parent[a] != a:
            parent[a] = parent[parent[a]]
            a = parent[a]
        return a

    tree, extra = [], []
    for k in order.tolist():
        i, j = candidates[k]
        ri, rj = find(i), find(j)
        if ri != rj:
            parent[ri] = rj
            tree.append((i, j))
        else:
            extra.append((i, j))
    keep = rng.random(len(extra)) < shape.keep_extra_edges
    edges = tree + [e for e, k in zip(extra, keep.tolist(), strict=True) if k]
    if shape.hall and nx > 1 and ny > 1:
        cx, cy = int(rng.integers(0, nx - 1)), int(rng.integers(0, ny - 1))
        a, b = cx * ny + cy, (cx + 1) * ny + cy
        edges += [(a, b + 1), (a + 1, b)]  # the two diagonals of the hall cell
        edges += [(a, b), (a, a + 1), (b, b + 1), (a + 1, b + 1)]  # and its walls are walkable
    unique = sorted({(min(i, j), max(i, j)) for i, j in edges})
    return FloorPlan(nodes=nodes, edges=np.array(unique, dtype=np.int64), spacing_m=(sx, sy))


def plan_route(
    plan: FloorPlan, length_m: float, rng: np.random.Generator, *, coverage: bool = False
) -> FloatArray:
    """Waypoints (K, 2) of a walk of exactly `length_m` metres along corridors.

    The walk starts at a random junction, prefers the corridors visited least, turns back only at
    dead ends or with 3 % probability, and ends part-way along its last corridor. With `coverage`
    (a mapping session) it sweeps the floor first: when every corridor at a junction is done it
    heads along a shortest path to the nearest corridor not yet driven.
    """
    if length_m <= 0.0:
        raise ValueError("route length must be positive")
    neighbours = plan.neighbours()
    visits = np.zeros(len(plan.edges), dtype=np.int64)
    node = int(rng.integers(0, len(plan.nodes)))
    previous = -1
    points = [plan.nodes[node]]
    travelled = 0.0
    while True:
        options = neighbours[node]
        forward = [(n, e) for n, e in options if n != previous] or options
        if previous >= 0 and len(forward) < len(options) and rng.random() < 0.03:
            forward = options
        counts = np.array([visits[e] for _, e in forward], dtype=np.float64)
        toward = _toward_unvisited(neighbours, visits, node) if coverage and counts.min() > 0 else None
        if toward is not None:
            nxt, edge = toward
        else:
            weight = np.exp(-(3.0 if coverage else 0.7) * (counts - counts.min()))
            choice = int(rng.choice(len(forward), p=weight / weight.sum()))
            nxt, edge = forward[choice]
        step = float(np.linalg.norm(plan.nodes[nxt] - plan.nodes[node]))
        if travelled + step >= length_m:
            frac = (length_m - travelled) / step
            points.append(plan.nodes[node] + frac * (plan.nodes[nxt] - plan.nodes[node]))
            break
        visits[edge] += 1
        travelled += step
        previous, node = node, nxt
        points.append(plan.nodes[node])
    return np.asarray(points, dtype=np.float64)


def _toward_unvisited(
    neighbours: list[list[tuple[int, int]]], visits: IntArray, start: int
) -> tuple[int, int] | None:
    """First (node, edge) step of a fewest-corridors path to a junction with an undriven corridor."""
    first: dict[int, tuple[int, int] | None] = {start: None}
    frontier = [start]
    while frontier:
        following = []
        for node in frontier:
            for nxt, edge in neighbours[node]:
                if nxt in first:
                    continue
                first[nxt] = first[node] or (nxt, edge)
                if any(visits[e] == 0 for _, e in neighbours[nxt]):
                    return first[nxt]
                following.append(nxt)
        frontier = following
    return None
