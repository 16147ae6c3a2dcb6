"""Experiment sweeps: a grid of overrides over one experiment, run cell by cell.

A spec (YAML, parsed here into frozen pydantic models) names a base
experiment and the overrides to cross::

    name: convergence
    base: ../env_a.yaml              # relative to the spec file
    set: []                          # fixed overrides, KEY=VALUE as in --set
    grid:                            # crossed: every combination is a cell
      planner.radius: [2, 3, 4, 5, 6]
      planner.walk_nodes: [50, 100, 300]
    tie:                             # copied: this key takes that key's value
      planner.fly_nodes: planner.walk_nodes
    seeds: 10                        # planner.seed = 0..9 (or a list)

Every cell is a fully resolved, validated ``Experiment`` (so a bad key or
value fails before anything runs, naming the field).  Its id hashes the
resolved experiment, so a changed base file or override makes new cells and
never reuses stale results.

Execution: a local process pool by default (``workers`` processes, a tqdm bar
on stderr), or a Dask distributed cluster when ``scheduler`` is given
("tcp://HOST:PORT"); workers receive the experiment itself, not a path, so
they need only the mmplan package.  The driver writes one JSON per cell as
soon as it finishes (temp file, fsync, rename: a reader never sees half a
file), so a killed run loses nothing finished and a rerun skips every cell
whose file exists.  A worker that dies takes only its running cells with it:
the pool is rebuilt and the unfinished cells run again (Dask reschedules them
itself).
"""

from __future__ import annotations

import concurrent.futures as cf
import gc
import hashlib
import itertools
import json
import multiprocessing
import os
import socket
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Optional, Union

from pydantic import Field, ValidationError, field_validator, model_validator

from mmplan.config import Experiment, PlainName, load_experiment
from mmplan.config_base import ConfigModel, format_validation_error
from mmplan.errors import ConfigError
from mmplan.fileio import check_output_dir, write_json_atomic
from mmplan.yamlfile import load_yaml_file

RESULT_SCHEMA = 1
MAX_POOL_RESTARTS = 3
CONNECT_TIMEOUT = "20s"  # to reach a Dask scheduler
MAX_WORKERS = 256  # local processes; more is a typo, not a machine
MAX_SLUG_CHARS = 150  # of a cell's file name (file systems allow 255 bytes)


class SweepSpec(ConfigModel):
    name: PlainName  # also the default result folder's name
    base: Path  # experiment YAML; relative paths are relative to the spec file
    out: Optional[Path] = None  # result directory; relative to the working directory (default results/sweeps/<name>)
    set: tuple[str, ...] = ()  # fixed overrides applied to every cell
    grid: dict[str, tuple[Any, ...]] = Field(default_factory=dict)  # dotted key -> values, crossed
    tie: dict[str, str] = Field(default_factory=dict)  # dotted key -> grid key whose value it copies
    seeds: Union[int, tuple[int, ...]] = 1  # planner.seed values: N means 0..N-1

    @field_validator("grid")
    @classmethod
    def _non_empty_values(cls, v: dict[str, tuple[Any, ...]]) -> dict[str, tuple[Any, ...]]:
        for key, values in v.items():
            if not values:
                raise ValueError(f"grid.{key} has no values")
        return v

    @field_validator("seeds")
    @classmethod
    def _seeds(cls, v):
        if isinstance(v, int) and v < 1:
            raise ValueError("must be >= 1 (a count) or a list of seeds")
        if not isinstance(v, int) and (not v or min(v) < 0):
            raise ValueError("a list of seeds must be non-empty and >= 0")
        return v

    @model_validator(mode="after")
    def _ties(self) -> "SweepSpec":
        for key, source in self.tie.items():
            if source not in self.grid:
                raise ValueError(f"tie.{key} = {source!r}: not a grid key (grid: {', '.join(self.grid) or 'empty'})")
            if key in self.grid:
                raise ValueError(f"tie.{key}: also a grid key")
        if "planner.seed" in self.grid or "planner.seed" in self.tie:
            raise ValueError("planner.seed is set by 'seeds', not grid/tie")
        return self

    @property
    def seed_list(self) -> tuple[int, ...]:
        return tuple(range(self.seeds)) if isinstance(self.seeds, int) else tuple(self.seeds)


def load_spec(path: Union[str, Path]) -> tuple[SweepSpec, Path]:
    """Read and validate a sweep spec (strictly, as experiments); returns it with its base experiment path resolved."""
    path, raw = load_yaml_file(path, "a sweep spec")
    if not isinstance(raw, dict):
        raise ConfigError(f"{path}: expected a YAML mapping with name, base, grid; got {'empty' if raw is None else type(raw).__name__}")
    try:
        spec = SweepSpec.model_validate_json(json.dumps(raw, default=str), strict=True)
    except ValidationError as err:
        raise ConfigError(format_validation_error(err, str(path), SweepSpec)) from None
    base = spec.base if spec.base.is_absolute() else (path.parent / spec.base)
    return spec, base


def _yaml_value(v: Any) -> str:
    return json.dumps(v)  # JSON is YAML: numbers, strings, lists round-trip through --set


@dataclass(frozen=True)
class Cell:
    cell_id: str
    overrides: tuple[str, ...]  # the KEY=VALUE overrides on top of the base (set + grid + tie + seed)
    params: dict  # dotted key -> value for this cell's grid, tie and seed keys
    experiment: dict  # the resolved Experiment (model_dump, JSON mode)

    @property
    def file_name(self) -> str:
        """Readable and unique (the id), and always one name inside the result folder: no '/' from a value."""
        slug = "_".join(f"{k.rsplit('.', 1)[-1]}-{v}" for k, v in self.params.items())
        slug = "".join("_" if c in "/\\" or ord(c) < 32 else c for c in slug)[:MAX_SLUG_CHARS]
        return f"{slug}-{self.cell_id[:10]}.json"


def expand_cells(spec: SweepSpec, base_path: Path) -> list[Cell]:
    """Every cell of the spec, validated (ConfigError names the first bad field)."""
    keys = list(spec.grid)
    cells: list[Cell] = []
    for combo in itertools.product(*(spec.grid[k] for k in keys)):
        for seed in spec.seed_list:
            params = dict(zip(keys, combo))
            for key, source in spec.tie.items():
                params[key] = params[source]
            params["planner.seed"] = seed
            overrides = tuple(spec.set) + tuple(f"{k}={_yaml_value(v)}" for k, v in params.items())
            experiment = load_experiment(base_path, overrides)
            dumped = experiment.model_dump(mode="json")
            digest = hashlib.sha1(json.dumps(dumped, sort_keys=True).encode()).hexdigest()
            cells.append(Cell(digest, overrides, params, dumped))
    return cells


def run_cell(cell: Cell) -> dict:
    """Build the roadmap and answer the query of one cell (runs in a worker)."""
    from mmplan.planner import MultiModalPlanner

    experiment = Experiment.model_validate(cell.experiment)
    t, cpu = time.perf_counter(), time.process_time()
    planner = MultiModalPlanner.from_experiment(experiment)
    try:
        result = planner.query(experiment.start, experiment.goal)
        wall, cpu_s = time.perf_counter() - t, time.process_time() - cpu
        record = {
            "schema": RESULT_SCHEMA,
            "cell_id": cell.cell_id,
            "params": cell.params,
            "overrides": list(cell.overrides),
            "experiment": experiment.name,
            "planner": experiment.planner.model_dump(mode="json"),
            "costs": experiment.costs.model_dump(mode="json"),
            "status": result.status,
            "energy_J": float(result.energy_J) if result.solved else None,
            "energy_breakdown": result.breakdown.to_dict(),
            "roadmap": result.roadmap.to_dict(),
            "timing_s": dict(result.timing_s, wall=wall, cpu=cpu_s),
            "worker": {"host": socket.gethostname(), "pid": os.getpid()},
        }
    finally:
        del planner
        gc.collect()
    return record


def read_result(path: Path) -> Optional[dict]:
    """A finished cell's record, or None if the file is missing or not a complete record."""
    try:
        data = json.loads(path.read_text())
    except (FileNotFoundError, json.JSONDecodeError):
        return None
    return data if isinstance(data, dict) and data.get("schema") == RESULT_SCHEMA else None


def load_results(out_dir: Union[str, Path]) -> list[dict]:
    """Every finished cell record in a sweep's result directory."""
    out = []
    for p in sorted(Path(out_dir).glob("*.json")):
        if p.name == "sweep.json":
            continue
        r = read_result(p)
        if r is not None:
            out.append(r)
    return out


@dataclass
class SweepReport:
    out_dir: Path
    cells: int
    skipped: int  # finished before this run
    ran: int  # finished in this run
    failed: list[tuple[str, str]] = field(default_factory=list)  # (file name, error)
    pool_restarts: int = 0
    wall_s: float = 0.0
    backend: str = "local"

    @property
    def complete(self) -> bool:
        return self.skipped + self.ran == self.cells


def _progress(total: int, initial: int, enabled: bool, desc: str):
    from tqdm import tqdm

    return tqdm(total=total, initial=initial, disable=not enabled, desc=desc, unit="cell", file=sys.stderr, dynamic_ncols=True)


def _run_local(pending: list[Cell], out_dir: Path, workers: int, bar, report: SweepReport) -> None:
    todo = {c.cell_id: c for c in pending}
    context = multiprocessing.get_context("spawn")  # no fork of a process holding OMPL/fcl state
    while todo:
        broken = False
        with cf.ProcessPoolExecutor(max_workers=min(workers, len(todo)), mp_context=context) as pool:
            futures = {pool.submit(run_cell, c): c for c in todo.values()}
            for fut in cf.as_completed(futures):
                cell = futures[fut]
                try:
                    record = fut.result()
                except cf.process.BrokenProcessPool:
                    broken = True
                    continue
                except Exception as exc:  # a cell's own failure: report it, keep going
                    report.failed.append((cell.file_name, f"{type(exc).__name__}: {exc}"))
                    todo.pop(cell.cell_id, None)
                    continue
                write_json_atomic(out_dir / cell.file_name, record)
                todo.pop(cell.cell_id, None)
                report.ran += 1
                bar.update(1)
        if broken:
            if report.pool_restarts >= MAX_POOL_RESTARTS:
                report.failed += [(c.file_name, "worker process died (pool restarts exhausted)") for c in todo.values()]
                return
            report.pool_restarts += 1
            bar.write(f"mmplan sweep: a worker died; restarting the pool for {len(todo)} unfinished cells")


def _connect(scheduler: str):
    """A Dask client on ``scheduler``, or ConfigError naming it (before anything is written)."""
    try:
        from distributed import Client
    except ImportError:
        raise ConfigError(f"--scheduler {scheduler}: needs Dask distributed (pip install 'dask[distributed]')") from None
    try:
        return Client(scheduler, timeout=CONNECT_TIMEOUT)
    except (OSError, TimeoutError) as exc:
        raise ConfigError(f"--scheduler {scheduler}: cannot connect ({exc})") from None


def _run_dask(pending: list[Cell], out_dir: Path, client, bar, report: SweepReport) -> None:
    from distributed import as_completed

    try:
        futures = client.map(run_cell, pending, pure=False)
        by_key = {f.key: c for f, c in zip(futures, pending)}
        for fut in as_completed(futures):
            cell = by_key[fut.key]
            if fut.status == "error":
                exc = fut.exception()
                report.failed.append((cell.file_name, f"{type(exc).__name__}: {exc}"))
                continue
            write_json_atomic(out_dir / cell.file_name, fut.result())
            report.ran += 1
            bar.update(1)
            fut.release()
    finally:
        client.close()


def run_sweep(
    spec: Union[SweepSpec, str, Path],
    out_dir: Union[str, Path, None] = None,
    scheduler: Optional[str] = None,
    workers: Optional[int] = None,
    progress: bool = True,
    base_path: Union[str, Path, None] = None,
) -> SweepReport:
    """Run every unfinished cell of ``spec`` and keep each result in ``out_dir``.

    ``spec`` is a SweepSpec (then ``base_path`` is its experiment file, default
    ``spec.base``) or the path of a spec YAML.  ``out_dir`` defaults to the
    spec's ``out``, else results/sweeps/<name>.  ``scheduler="tcp://HOST:PORT"``
    runs the cells on that Dask cluster; otherwise a local process pool of
    ``workers`` (default: CPU count) processes runs them.
    """
    t0 = time.perf_counter()
    if isinstance(spec, SweepSpec):
        base = Path(base_path) if base_path is not None else spec.base
    else:
        spec, base = load_spec(spec)
    if workers is not None and not 1 <= workers <= MAX_WORKERS:
        raise ConfigError(f"--workers {workers}: must be in 1..{MAX_WORKERS}")
    if scheduler is not None and not scheduler.startswith(("tcp://", "tls://", "inproc://", "ucx://")):
        raise ConfigError(f"--scheduler {scheduler!r}: expected an address like tcp://HOST:PORT")
    out = Path(out_dir) if out_dir is not None else (spec.out if spec.out is not None else Path("results") / "sweeps" / spec.name)
    check_output_dir(out, "--out" if out_dir is not None else "the spec's out")
    try:
        cells = expand_cells(spec, base)
    except ConfigError as err:
        raise ConfigError(f"sweep {spec.name!r}, a cell's experiment: {err}") from None
    pending = [c for c in cells if read_result(out / c.file_name) is None]
    client = _connect(scheduler) if pending and scheduler else None
    try:
        out.mkdir(parents=True, exist_ok=True)
        write_json_atomic(out / "sweep.json", {"spec": spec.model_dump(mode="json"), "base": str(base), "cells": len(cells)})
    except BaseException:
        if client is not None:
            client.close()
        raise
    report = SweepReport(out, len(cells), len(cells) - len(pending), 0, backend="dask" if scheduler else "local")
    with _progress(len(cells), report.skipped, progress, spec.name) as bar:
        if client is not None:
            _run_dask(pending, out, client, bar, report)
        elif pending:
            _run_local(pending, out, workers or os.cpu_count() or 1, bar, report)
    report.wall_s = time.perf_counter() - t0
    return report
