"""The README's cost model ("Cost model" table), written out edge by edge from the raw cost
parameters: an independent recomputation of a path's energy for tests to compare against."""

import math


def readme_energy_J(costs, waypoints) -> dict:
    """Energy terms of a path: ``costs`` a CostConfig, ``waypoints`` (position, mode name) pairs."""
    walk_J = fly_J = climb_J = transition_J = 0.0
    for (p, mode_a), (q, mode_b) in zip(waypoints[:-1], waypoints[1:]):
        d = math.dist(p, q)
        if mode_a == mode_b == "walk":
            walk_J += costs.walk_power_W * d / costs.walk_speed_mps
        else:
            fly_J += costs.hover_power_W * d / costs.flight_speed_mps
            climb_J += costs.mass_kg * costs.gravity_mps2 * max(q[2] - p[2], 0.0)
        if mode_a != mode_b:
            transition_J += costs.transition_power_W * costs.transition_time_s
    return {"walk_J": walk_J, "fly_J": fly_J, "climb_J": climb_J, "transition_J": transition_J, "total_J": walk_J + fly_J + climb_J + transition_J}


def result_waypoints(result) -> list:
    return [(tuple(float(v) for v in w.position), w.mode.value) for w in result.waypoints]
