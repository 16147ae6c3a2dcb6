"""CLI commands for saved roadmaps: ``mmplan roadmap build``, ``mmplan query`` and ``plan --roadmap``.

    mmplan roadmap build EXP.yaml --out map.npz     # build once (the experiment's planner settings)
    mmplan plan EXP.yaml --roadmap map.npz          # plan on it (same world, robot, costs, R, modes)
    mmplan query map.npz queries.yaml [--json F]    # many start/goal pairs, one result each

A queries file is a YAML mapping ``queries:`` with a list of ``{start: POSE, goal: POSE}``
(POSE as in an experiment: position, mode, yaw).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import yaml
from pydantic import ValidationError

from mmplan.config import PoseConfig
from mmplan.errors import ConfigError, MmplanError
from mmplan.fileio import write_json_atomic


def add_plan_arguments(plan_parser: argparse.ArgumentParser) -> None:
    plan_parser.add_argument("--roadmap", metavar="NPZ", help="plan on a saved roadmap (`mmplan roadmap build`) instead of building one")


def _writable_target(path: str, flag: str) -> Path:
    target = Path(path)
    if target.is_dir():
        raise ConfigError(f"{flag} {path}: is a directory")
    if not target.parent.is_dir():
        raise ConfigError(f"{flag} {path}: folder {target.parent} does not exist")
    return target


def cmd_roadmap_build(args) -> int:
    from mmplan.cli import _experiment
    from mmplan.planner import MultiModalPlanner
    from mmplan.roadmap_file import save_roadmap

    out = _writable_target(args.out, "--out")
    experiment = _experiment(args)
    planner = MultiModalPlanner.from_experiment(experiment).build(progress=sys.stderr.isatty(), force=getattr(args, "force", False))
    save_roadmap(out, experiment, planner.nodes, planner.edges)
    t = planner.timing_s["roadmap"]
    print(f"{experiment.name}: {len(planner.nodes)} nodes, {len(planner.edges)} edges, built in {t:.2f} s -> {out}")
    return 0


def _read_queries(path: str) -> list[tuple[PoseConfig, PoseConfig]]:
    try:
        raw = yaml.safe_load(Path(path).read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise ConfigError(f"{path}: no such file") from None
    except (OSError, UnicodeDecodeError, yaml.YAMLError):
        raise ConfigError(f"{path}: not a readable YAML file") from None
    if not isinstance(raw, dict) or not isinstance(raw.get("queries"), list) or not raw["queries"]:
        raise ConfigError(f"{path}: expected a mapping with a non-empty list 'queries' of {{start, goal}}")
    unknown = sorted(set(raw) - {"queries"})
    if unknown:
        raise ConfigError(f"{path}: unknown key '{unknown[0]}' (valid: queries)")
    out = []
    for i, q in enumerate(raw["queries"]):
        if not isinstance(q, dict) or set(q) != {"start", "goal"}:
            raise ConfigError(f"{path}: queries[{i}] must have exactly the keys start and goal")
        poses = []
        for key in ("start", "goal"):
            try:
                poses.append(PoseConfig.model_validate(q[key]))
            except ValidationError as err:
                first = err.errors()[0]
                field = ".".join(str(p) for p in first["loc"])
                raise ConfigError(f"{path}: queries[{i}].{key}.{field} = {first.get('input')!r:.200}: {first['msg']}") from None
        out.append((poses[0], poses[1]))
    return out


def cmd_query(args) -> int:
    from mmplan.planner import MultiModalPlanner
    from mmplan.roadmap_file import load_roadmap

    target = _writable_target(args.json, "--json") if args.json else None
    roadmap = load_roadmap(args.roadmap)
    queries = _read_queries(args.queries)
    planner = MultiModalPlanner.from_roadmap(roadmap).build(progress=sys.stderr.isatty())
    results = []
    for i, (start, goal) in enumerate(queries):
        try:
            r = planner.query(start, goal)
            entry = r.to_dict()
        except MmplanError as err:  # this pair cannot be planned (e.g. its start is in a box): say so, go on
            entry = {"status": "invalid", "message": str(err)}
        entry["query"] = i
        results.append(entry)
        energy = entry.get("energy_J")
        print(f"query {i}: {entry['status']}" + (f", {energy:.1f} J" if energy is not None else f": {entry['message']}"), file=sys.stderr)
    doc = {"roadmap": str(args.roadmap), "fingerprint": roadmap.fingerprint, "results": results}
    if target:
        write_json_atomic(target, doc)
    else:
        print(json.dumps(doc, indent=2, allow_nan=False))
    return 0 if all(r["status"] == "solved" for r in results) else 1


def register(sub, experiment_args) -> None:
    """Add ``roadmap build`` and ``query`` to the mmplan command line."""
    roadmap = sub.add_parser("roadmap", help="build and save a roadmap for reuse").add_subparsers(dest="roadmap_command", required=True)
    p = roadmap.add_parser("build", help="build the experiment's roadmap and save it (.npz)")
    experiment_args(p)
    p.add_argument("--out", required=True, metavar="NPZ", help="where to write the roadmap")
    p.set_defaults(func=cmd_roadmap_build)
    p = sub.add_parser("query", help="answer many start/goal pairs on a saved roadmap, one JSON")
    p.add_argument("roadmap", help="roadmap file from `mmplan roadmap build`")
    p.add_argument("queries", help="YAML file: queries: [{start: POSE, goal: POSE}, ...]")
    p.add_argument("--json", metavar="FILE", help="write the results there (default: stdout)")
    p.set_defaults(func=cmd_query)
