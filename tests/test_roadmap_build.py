"""The roadmap OMPL's PRM builds from the edge table: every screened edge and nothing else, the
same graph as when fcl decides each candidate in the callbacks, and the same from a saved roadmap."""

import numpy as np
import pytest

from mmplan.planner import MultiModalPlanner
from mmplan.roadmap_file import load_roadmap, save_roadmap
from mmplan.world import overlapping_pairs


def _with(experiment, **planner):
    return experiment.model_copy(update={"planner": experiment.planner.model_copy(update=planner)})


def _as_set(edges: np.ndarray) -> set:
    return {tuple(sorted(e)) for e in edges.tolist()}


@pytest.fixture(scope="module")
def small():
    from mmplan.config import experiment_from_dict
    from tests.conftest import MINIMAL

    e = experiment_from_dict(MINIMAL, "minimal.yaml")
    return _with(e, walk_nodes=70, fly_nodes=70, improve=0)


def test_prms_graph_holds_exactly_the_tables_edges_and_the_table_answers_every_r_ball_pair(small):
    fast = MultiModalPlanner.from_experiment(small).build()
    slow = MultiModalPlanner.from_experiment(small, batch_edges=False).build()  # fcl decides every candidate of every R-ball
    assert len(fast.edges) > 300
    assert _as_set(fast._edges_from_ompl()) == _as_set(fast.edges) == _as_set(slow.edges)
    assert fast.ompl_edges == len(fast.edges) == slow.ompl_edges  # no edge twice, none outside the table
    assert fast.motion_checks == {"table": slow.motion_checks["fcl"], "fcl": 0}  # each R-ball pair, from the table
    assert slow.motion_checks["fcl"] > len(slow.edges)  # some candidates are blocked or longer than R
    a, b = fast.query(small.start, small.goal), slow.query(small.start, small.goal)
    assert a.solved and b.solved
    assert [w.position.tolist() for w in a.waypoints] == [w.position.tolist() for w in b.waypoints]
    assert a.energy_J == b.energy_J and a.roadmap_weight_J == pytest.approx(b.roadmap_weight_J, rel=1e-12)


def test_a_saved_roadmap_gives_prm_the_same_graph_and_path(small, tmp_path):
    built = MultiModalPlanner.from_experiment(small).build()
    path = save_roadmap(tmp_path / "map.npz", small, built.nodes, built.edges)
    reused = MultiModalPlanner.from_roadmap(load_roadmap(path), small).build()
    assert _as_set(reused._edges_from_ompl()) == _as_set(built._edges_from_ompl()) == _as_set(reused.edges)
    assert reused.motion_checks["table"] == built.motion_checks["table"]
    a, b = built.query(small.start, small.goal), reused.query(small.start, small.goal)
    assert a.solved and [w.position.tolist() for w in a.waypoints] == [w.position.tolist() for w in b.waypoints] and a.energy_J == b.energy_J


def test_the_broad_phase_across_several_mask_words_and_item_chunks():
    rng = np.random.default_rng(11)
    n_items, n_boxes = 70_000, 130  # more than one chunk of items, three 64-bit words of boxes
    lo = rng.uniform(0, 60, (n_items, 3))
    hi = lo + rng.uniform(0, 4, (n_items, 3))
    box_lo = rng.uniform(0, 60, (n_boxes, 3))
    box_hi = box_lo + rng.uniform(0.2, 6, (n_boxes, 3))
    box_lo[-1], box_hi[-1] = hi[-1], hi[-1] + 1.0  # the last box touches the last item corner to corner: no overlap
    item, box = overlapping_pairs(lo, hi, box_lo, box_hi)
    brute = np.all((lo[:, None] < box_hi[None]) & (hi[:, None] > box_lo[None]), axis=2)
    want_item, want_box = np.nonzero(brute)
    assert len(want_item) > 1000 and not brute[-1, -1] and brute[:, 64:].any()
    assert item.tolist() == want_item.tolist() and box.tolist() == want_box.tolist()  # each pair once, by item then box
