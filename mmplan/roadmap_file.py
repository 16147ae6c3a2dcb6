"""Roadmap files: a built MM-PRM roadmap saved as .npz and reused across runs and queries.

A file holds the nodes (base points, headings, modes, surfaces), the valid
edges between them, the experiment it was built from (as JSON) and a
fingerprint: the SHA-256 of the world, robot, costs, connection radius and
modes, and of the walking regions derived from them with the model's friction and the
RG-limited gait table (a region no trot holds has no walk edges), which are everything
the nodes and edges depend on.  A file is only
used for an experiment with the same fingerprint; anything else (another
world, changed costs, a file of another format) is refused with one line.
Edge weights are not stored: they follow from the costs the fingerprint covers.
"""

from __future__ import annotations

import dataclasses
import hashlib
import io
import json
import zipfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from mmplan.config import Experiment
from mmplan.errors import ConfigError
from mmplan.fileio import write_bytes_atomic
from mmplan.statespaces.sampler import NodeSet
from mmplan.world import walk_regions

FORMAT = "mmplan-roadmap-1"
_ARRAYS = {"positions_m": (np.float64, 2), "yaws_rad": (np.float64, 1), "modes": (np.int64, 1), "surface_ids": (np.int64, 1), "edges": (np.int64, 2)}


def fingerprint(experiment: Experiment) -> str:
    """SHA-256 of what a roadmap depends on: world, robot, costs (not their ``source`` label), R,
    modes, and the walking regions (``mmplan.world.walk_regions``: friction, walkability, speed)."""
    data = {
        "walk_regions": [dataclasses.asdict(r) for r in walk_regions(experiment)],
        "world": experiment.world.model_dump(mode="json"),
        "robot": experiment.robot.model_dump(mode="json"),
        "costs": experiment.costs.model_dump(mode="json", exclude={"source"}),
        "radius": experiment.planner.radius,
        "modes": [m.value for m in experiment.planner.modes],
    }
    return hashlib.sha256(json.dumps(data, sort_keys=True, separators=(",", ":")).encode()).hexdigest()


@dataclass(frozen=True)
class RoadmapFile:
    path: Path
    experiment: Experiment  # what it was built from
    fingerprint: str
    nodes: NodeSet
    edges: np.ndarray  # (m, 2) valid edges, node indices

    def check_matches(self, experiment: Experiment) -> None:
        """Refuse to use this roadmap for an experiment it was not built for."""
        mine = fingerprint(experiment)
        if mine != self.fingerprint:
            raise ConfigError(
                f"{self.path}: roadmap built for another world, robot, costs, radius, modes or friction gait "
                f"(fingerprint {self.fingerprint[:12]}, this experiment {mine[:12]}); rebuild it with `mmplan roadmap build`"
            )


def save_roadmap(path: str | Path, experiment: Experiment, nodes: NodeSet, edges: np.ndarray) -> Path:
    """Write the roadmap atomically (a reader never sees half a file)."""
    buffer = io.BytesIO()
    np.savez_compressed(
        buffer,
        format=np.array(FORMAT),
        fingerprint=np.array(fingerprint(experiment)),
        experiment=np.array(experiment.model_dump_json()),
        positions_m=nodes.positions_m,
        yaws_rad=nodes.yaws_rad,
        modes=nodes.modes.astype(np.int64),
        surface_ids=nodes.surface_ids.astype(np.int64),
        edges=np.asarray(edges, dtype=np.int64).reshape(-1, 2),
    )
    return write_bytes_atomic(path, buffer.getvalue())


def load_roadmap(path: str | Path) -> RoadmapFile:
    """Read and check a roadmap file; ConfigError (one line) for anything that is not a sound one."""
    path = Path(path)
    if not path.is_file():
        raise ConfigError(f"{path}: no such roadmap file")
    try:
        with np.load(path, allow_pickle=False) as data:
            arrays = {k: data[k] for k in data.files}
    except (OSError, ValueError, zipfile.BadZipFile, EOFError):
        raise ConfigError(f"{path}: not an mmplan roadmap file (expected an .npz written by `mmplan roadmap build`)") from None
    if str(arrays.get("format", "")) != FORMAT:
        raise ConfigError(f"{path}: not an mmplan roadmap file of format {FORMAT}")
    try:
        experiment = Experiment.model_validate_json(str(arrays["experiment"]))
        stored = str(arrays["fingerprint"])
        for key, (dtype, ndim) in _ARRAYS.items():
            if arrays[key].dtype != dtype or arrays[key].ndim != ndim:
                raise ValueError(key)
    except (KeyError, ValueError):
        raise ConfigError(f"{path}: damaged roadmap file") from None
    if fingerprint(experiment) != stored:
        raise ConfigError(f"{path}: damaged roadmap file (its fingerprint does not match the experiment it records)")
    n = len(arrays["positions_m"])
    edges = arrays["edges"]
    sizes_ok = arrays["positions_m"].shape[1:] == (3,) and all(len(arrays[k]) == n for k in ("yaws_rad", "modes", "surface_ids"))
    if not sizes_ok or edges.shape[1:] != (2,) or (len(edges) and (edges.min() < 0 or edges.max() >= n)) or not np.all(np.isfinite(arrays["positions_m"])):
        raise ConfigError(f"{path}: damaged roadmap file (inconsistent arrays)")
    nodes = NodeSet(arrays["positions_m"], arrays["yaws_rad"], arrays["modes"], arrays["surface_ids"], 0)
    return RoadmapFile(path, experiment, stored, nodes, edges)
