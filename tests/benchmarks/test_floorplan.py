"""Floor plans are connected corridor grids; routes follow them for exactly the planned length."""

from __future__ import annotations

import numpy as np

from app.benchmarks.generate.floorplan import FloorPlan, FloorPlanShape, build_floor_plan, plan_route


def _components(plan: FloorPlan) -> int:
    parent = list(range(len(plan.nodes)))

    def find(a: int) -> int:
        while parent[a] != a:
            a = parent[a]
        return a

    for i, j in plan.edges.tolist():
        parent[find(i)] = find(j)
    return len({find(i) for i in range(len(plan.nodes))})


def test_floor_plans_are_connected_grids_with_loops() -> None:
    for seed in range(10):
        plan = build_floor_plan(FloorPlanShape(5, 4, (18.0, 12.0), hall=True), np.random.default_rng(seed))
        assert len(plan.nodes) == 20
        assert _components(plan) == 1
        assert len(plan.edges) > len(plan.nodes) - 1  # more than a tree: there are loops
        # Corridors run along the grid (or across the hall) with the module's spacing ±10 %.
        d = np.abs(plan.nodes[plan.edges[:, 1]] - plan.nodes[plan.edges[:, 0]])
        straight = (d.min(axis=1) < 1e-9) & (d.max(axis=1) > 0)
        assert np.sum(~straight) <= 2  # only the two hall diagonals
        lengths = d.max(axis=1)[straight]
        assert lengths.min() > 0.8 * 12.0 and lengths.max() < 1.2 * 18.0


def test_route_has_exactly_the_planned_length_along_corridors() -> None:
    plan = build_floor_plan(FloorPlanShape(4, 3, (14.0, 10.0)), np.random.default_rng(1))
    route = plan_route(plan, 333.3, np.random.default_rng(2))
    length = np.linalg.norm(np.diff(route, axis=0), axis=1).sum()
    assert abs(length - 333.3) < 1e-9
    # Every leg but the last joins two junctions of the plan.
    nodes = {tuple(p) for p in plan.nodes.tolist()}
    assert all(tuple(p) in nodes for p in route[:-1].tolist())


def test_a_mapping_route_sweeps_the_floor() -> None:
    for seed in range(10):
        plan = build_floor_plan(FloorPlanShape(4, 3, (14.0, 10.0)), np.random.default_rng(seed))
        route = plan_route(plan, 1.5 * plan.total_length_m, np.random.default_rng(100 + seed), coverage=True)
        legs = {
            tuple(sorted((tuple(a), tuple(b))))
            for a, b in zip(route[:-1].tolist(), route[1:].tolist(), strict=True)
        }
        corridors = {
            tuple(sorted((tuple(plan.nodes[i]), tuple(plan.nodes[j])))) for i, j in plan.edges.tolist()
        }
        assert len(legs & corridors) >= 0.9 * len(corridors), seed
