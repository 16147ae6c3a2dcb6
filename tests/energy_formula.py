"""The README's cost model ("Cost model"), written out from the raw cost parameters: an independent
recomputation of a path's energy for tests to compare against (the flight time by numerical
integration of the speed envelope, not the library's trapezoid pass)."""

import math

from scipy.integrate import quad


def _walks(a, b):
    return a == "walk" and b == "walk"


def _heading(p, q):
    dx, dy = q[0] - p[0], q[1] - p[1]
    return math.atan2(dy, dx) if math.hypot(dx, dy) > 1e-6 else None


def _turn(costs, before, after):
    if before is None or after is None:
        return 0.0
    angle = abs(math.remainder(after - before, 2 * math.pi))
    return costs.turn_J_per_rad * angle if angle > costs.turn_in_place_rad else 0.0


def envelope_time_s(points, v_max, accel, corner_min_frac, lateral_accel=None):
    """∫ ds / v(s), v(s) = min(v_max, min_k sqrt(v_k² + 2 a |s − s_k|)) along the polyline (README)."""
    return sum(envelope_edge_times_s(points, v_max, accel, corner_min_frac, lateral_accel)[1])


def fillet_radius_m(a, b):
    """Radius of the circle tangent to both edges (vectors) of a corner at half the shorter one's length
    from the vertex: the tangent length d and the radius r of a turn by θ satisfy d = r·tan(θ/2), and
    tan(θ/2) = sin θ / (1 + cos θ) = |a × b| / (|a||b| + a·b); inf for a straight vertex."""
    cross = math.hypot(a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])
    if cross == 0.0 and sum(x * y for x, y in zip(a, b)) > 0:
        return math.inf
    d = 0.5 * min(math.hypot(*a), math.hypot(*b))
    return d * (math.hypot(*a) * math.hypot(*b) + sum(x * y for x, y in zip(a, b))) / cross if cross > 0.0 else 0.0


def envelope_edge_times_s(points, v_max, accel, corner_min_frac, lateral_accel=None):
    """(the polyline's edges (start, end), the seconds of ∫ ds / v(s) on each); ``lateral_accel``:
    each corner also at most sqrt(lateral_accel · its fillet radius)."""
    pts = [points[0]]
    for p in points[1:]:
        if math.dist(p, pts[-1]) > 1e-6:
            pts.append(p)
    if len(pts) < 2:
        return [], []
    s = [0.0]
    for p, q in zip(pts[:-1], pts[1:]):
        s.append(s[-1] + math.dist(p, q))
    limits = [0.0]
    for k in range(1, len(pts) - 1):
        a = [pts[k][i] - pts[k - 1][i] for i in range(3)]
        b = [pts[k + 1][i] - pts[k][i] for i in range(3)]
        cos = sum(x * y for x, y in zip(a, b)) / (math.hypot(*a) * math.hypot(*b))
        v = v_max * max(corner_min_frac, 1 - math.acos(max(-1.0, min(1.0, cos))) / math.pi)
        if lateral_accel is not None:
            v = min(v, math.sqrt(lateral_accel * fillet_radius_m(a, b)))
        limits.append(v)
    limits.append(0.0)

    def inv_speed(x):
        return 1.0 / min([v_max] + [math.sqrt(v * v + 2 * accel * abs(x - sk)) for v, sk in zip(limits, s)])

    # the envelope's kinks, where quad needs a breakpoint to stay accurate to 1e-10 s: where a vertex's
    # ramps reach v_max, and where the ramps of neighbouring vertices cross
    kinks = [sk + d * (v_max * v_max - v * v) / (2 * accel) for v, sk in zip(limits, s) for d in (-1, 1)]
    kinks += [(v1 * v1 - v0 * v0 + 2 * accel * (s0 + s1)) / (4 * accel) for v0, v1, s0, s1 in zip(limits[:-1], limits[1:], s[:-1], s[1:])]

    def integral(a, b):
        inside = sorted(k for k in kinks if a < k < b)
        return quad(inv_speed, a, b, points=inside or None, limit=200, epsabs=1e-10, epsrel=1e-10)[0]

    times = [integral(a, b) for a, b in zip(s[:-1], s[1:])]
    return list(zip(pts[:-1], pts[1:])), times


def readme_energy_J(costs, waypoints) -> dict:
    """Energy terms of a path: ``costs`` a CostConfig, ``waypoints`` (position, mode name) pairs."""
    walk_J = fly_J = climb_J = transition_J = turn_J = run_J = 0.0
    c_t = costs.transition_power_W * costs.transition_time_s
    climb = costs.mass_kg * costs.gravity_mps2 if costs.climb_J_per_m is None else costs.climb_J_per_m
    # segments: maximal runs of walk edges and of edges with a fly end
    runs = []
    for i in range(len(waypoints) - 1):
        w = _walks(waypoints[i][1], waypoints[i + 1][1])
        if runs and runs[-1][0] == w:
            runs[-1][2] = i + 1
        else:
            runs.append([w, i, i + 1])
    arrival = None
    for walks, i, j in runs:
        pts = [waypoints[k][0] for k in range(i, j + 1)]
        modes = [waypoints[k][1] for k in range(i, j + 1)]
        length = sum(math.dist(p, q) for p, q in zip(pts[:-1], pts[1:]))
        if walks:
            walk_J += costs.walk_power_W * length / costs.walk_speed_mps
            run_J += costs.walk_run_J if length > 0 else 0.0
            heading = arrival
            for p, q in zip(pts[:-1], pts[1:]):
                h = _heading(p, q)
                if h is not None:
                    turn_J += _turn(costs, heading, h)
                    heading = h
            arrival = heading
            continue
        for a, b in zip(modes[:-1], modes[1:]):
            if a != b:
                transition_J += c_t + (costs.takeoff_J if a == "walk" else costs.landing_J)
        climb_J += climb * sum(max(q[2] - p[2], 0.0) for p, q in zip(pts[:-1], pts[1:]))
        prof = costs.flight_profile
        if arrival is None:  # a path that starts with a flight faces its first edge
            arrival = next((h for h in (_heading(p, q) for p, q in zip(pts[:-1], pts[1:])) if h is not None), None)
        if prof is None:
            t = length / costs.flight_speed_mps
            last = next((h for h in (_heading(p, q) for p, q in reversed(list(zip(pts[:-1], pts[1:])))) if h is not None), None)
            arrival = last if last is not None else arrival
        else:
            poly = [pts[0]]
            if modes[0] == "walk":
                poly.append((pts[0][0], pts[0][1], pts[0][2] + prof.takeoff_height_m))
            poly += pts[1:-1]
            last = pts[-1]
            poly.append((last[0], last[1], last[2] + prof.approach_height_m) if modes[-1] == "walk" else last)
            edges, times = envelope_edge_times_s(poly, costs.flight_speed_mps, prof.accel_mps2, prof.corner_min_frac, prof.lateral_accel_mps2)
            t = sum(times)
            # the heading turns toward each mostly horizontal edge at the yaw rate, for the time spent on it
            for (p, q), dt in zip(edges, times):
                if math.hypot(q[0] - p[0], q[1] - p[1]) > 0.3 * math.dist(p, q):
                    target = _heading(p, q)
                    if arrival is None:
                        arrival = target
                    else:
                        arrival += max(-prof.yaw_rate_radps * dt, min(prof.yaw_rate_radps * dt, math.remainder(target - arrival, 2 * math.pi)))
        fly_J += costs.hover_power_W * t
    total = walk_J + fly_J + climb_J + transition_J + turn_J + run_J
    return {"walk_J": walk_J, "fly_J": fly_J, "climb_J": climb_J, "transition_J": transition_J, "turn_J": turn_J, "walk_run_J": run_J, "total_J": total}


def result_waypoints(result) -> list:
    return [(tuple(float(v) for v in w.position), w.mode.value) for w in result.waypoints]
