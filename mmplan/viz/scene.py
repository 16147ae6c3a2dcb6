"""What the Meshcat scene contains, then (separately) how it is sent to meshcat.

:func:`build_scene` is pure: it decides which objects appear, where, and in
which colour, from an experiment, a plan result and optionally a simulated
trajectory; tests inspect the :class:`SceneSpec` without a browser.
:func:`draw_scene` sends a spec to a ``meshcat.Visualizer`` (imported
lazily by the caller).

Everything is drawn below one node, ``/mmplan``, shifted so the world's
centre sits at the viewer origin: meshcat 0.3.2's orbit camera always looks
at the origin, so this is how the camera frames the scene.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Optional, Sequence

import numpy as np

from mmplan.config import Experiment
from mmplan.modes import Mode
from mmplan.viz import playback as pb
from mmplan.viz import robot as rb

# Colours (0xRRGGBB).  The screenshot test looks for the path colours (drawn
# unlit, so their pixels are exact) and the robot body colour.
GROUND_COLOR = 0xDCDCDC
OBSTACLE_COLOR = 0x8C96A5
PLATFORM_COLOR = 0xC9A66B
PATCH_COLOR = 0x7EC8E3  # a patch of ground with its own friction (world.patches)
PATCH_THICKNESS_M = 0.01  # m, drawn as a slab this thick on the ground
WALK_NODE_COLOR = 0x2CA02C
FLY_NODE_COLOR = 0x1F77B4
EDGE_COLOR = 0x9A9A9A
PATH_COLOR = {Mode.WALK: 0xFF6600, Mode.FLY: 0xE6007E}
START_COLOR = 0x00C8C8
GOAL_COLOR = 0x8000FF

PATH_RADIUS_M = 0.08
NODE_SIZE_M = 0.2
MARKER_RADIUS_M = 0.15
GROUND_THICKNESS_M = 0.02

ROOT = "mmplan"


@dataclass(frozen=True)
class BoxItem:
    name: str  # path below /mmplan
    center_W: np.ndarray  # (3,) m
    size_m: np.ndarray  # (3,) m, full edge lengths
    color: int
    opacity: float = 1.0


@dataclass(frozen=True)
class PointsItem:
    name: str
    positions_W: np.ndarray  # (n, 3) m
    color: int
    size_m: float


@dataclass(frozen=True)
class LinesItem:
    """Thin line segments (roadmap edges)."""

    name: str
    starts_W: np.ndarray  # (m, 3)
    ends_W: np.ndarray  # (m, 3)
    color: int


@dataclass(frozen=True)
class TubeItem:
    """A path segment drawn as an unlit cylinder from start_W to end_W."""

    name: str
    start_W: np.ndarray  # (3,)
    end_W: np.ndarray  # (3,)
    radius_m: float
    color: int
    mode: Mode


@dataclass(frozen=True)
class SphereItem:
    name: str
    center_W: np.ndarray
    radius_m: float
    color: int


@dataclass(frozen=True)
class CameraSpec:
    position_W: np.ndarray  # (3,) m
    target_W: np.ndarray  # (3,) m; also the world point placed at the viewer origin


@dataclass(frozen=True)
class RobotSpec:
    geometry: rb.RobotGeometry
    parts: tuple[rb.PartShape, ...]
    frames: pb.RobotFrames


@dataclass(frozen=True)
class SceneSpec:
    boxes: tuple[BoxItem, ...]
    points: tuple[PointsItem, ...]
    lines: tuple[LinesItem, ...]
    tubes: tuple[TubeItem, ...]
    spheres: tuple[SphereItem, ...]
    camera: CameraSpec
    robot: RobotSpec
    notes: tuple[str, ...] = field(default=())  # what was left out and why (printed by view)
    title: str = "mmplan"  # the page title: experiment, result

    def legend(self) -> list[tuple[str, int]]:
        """(label, colour) of every kind of object the scene shows, for the page's key."""
        names = [it.name for group in (self.boxes, self.points, self.lines, self.spheres) for it in group]
        entries = [("ground", GROUND_COLOR)]
        for prefix, label, color in (
            ("world/obstacle_", "obstacle", OBSTACLE_COLOR),
            ("world/platform_", "walkable platform", PLATFORM_COLOR),
            ("world/patch_", "friction patch", PATCH_COLOR),
            ("roadmap/walk_nodes", "walk nodes", WALK_NODE_COLOR),
            ("roadmap/fly_nodes", "fly nodes", FLY_NODE_COLOR),
            ("roadmap/edges", "roadmap edges", EDGE_COLOR),
        ):
            if any(n.startswith(prefix) for n in names):
                entries.append((label, color))
        for mode in (Mode.WALK, Mode.FLY):
            if any(t.mode is mode for t in self.tubes):
                entries.append((f"path: {mode.value}", PATH_COLOR[mode]))
        entries += [("start", START_COLOR), ("goal", GOAL_COLOR), ("robot", rb.BODY_COLOR)]
        return entries

    def item(self, name: str) -> Any:
        for group in (self.boxes, self.points, self.lines, self.tubes, self.spheres):
            for it in group:
                if it.name == name:
                    return it
        raise KeyError(name)


def _path_safe(name: str) -> str:
    """A patch name as one component of a Meshcat path."""
    return "".join(c if c.isalnum() or c in "-_" else "_" for c in name)[:40]


def world_items(experiment: Experiment) -> list[BoxItem]:
    """Ground slab, the friction patches on it, and every world box; walkable platforms get their own tint."""
    lo = np.asarray(experiment.world.bounds.min, dtype=float)
    hi = np.asarray(experiment.world.bounds.max, dtype=float)
    ground = BoxItem(
        "world/ground",
        np.array([(lo[0] + hi[0]) / 2, (lo[1] + hi[1]) / 2, lo[2] - GROUND_THICKNESS_M / 2]),
        np.array([hi[0] - lo[0], hi[1] - lo[1], GROUND_THICKNESS_M]),
        GROUND_COLOR,
    )
    items = [ground]
    for i, patch in enumerate(experiment.world.patches):
        p_lo, p_hi = np.asarray(patch.min, dtype=float), np.asarray(patch.max, dtype=float)
        items.append(
            BoxItem(
                f"world/patch_{i:03d}" + (f"_{_path_safe(patch.name)}" if patch.name else ""),
                np.array([(p_lo[0] + p_hi[0]) / 2, (p_lo[1] + p_hi[1]) / 2, lo[2] + PATCH_THICKNESS_M / 2]),
                np.array([p_hi[0] - p_lo[0], p_hi[1] - p_lo[1], PATCH_THICKNESS_M]),
                PATCH_COLOR,
                0.9,
            )
        )
    for i, box in enumerate(experiment.world.boxes):
        kind = "platform" if box.walkable else "obstacle"
        items.append(
            BoxItem(
                f"world/{kind}_{i:03d}",
                np.asarray(box.center, dtype=float),
                np.asarray(box.size, dtype=float),
                PLATFORM_COLOR if box.walkable else OBSTACLE_COLOR,
                1.0 if box.walkable else 0.85,
            )
        )
    return items


def roadmap_items(roadmap: Any, show_edges: bool) -> tuple[list[PointsItem], list[LinesItem]]:
    """Walk and fly nodes in two colours; edges (optional) as thin grey lines."""
    if roadmap is None:
        return [], []
    positions = np.asarray(roadmap.positions, dtype=float).reshape(-1, 3)
    modes = np.asarray(roadmap.modes).reshape(-1)
    points = []
    for mode, color in ((Mode.WALK, WALK_NODE_COLOR), (Mode.FLY, FLY_NODE_COLOR)):
        sel = positions[modes == mode.index]
        if len(sel):
            # nodes on surfaces are lifted by half a marker so the floor does not hide them
            shown = sel + np.array([0.0, 0.0, NODE_SIZE_M / 2.0]) if mode is Mode.WALK else sel
            points.append(PointsItem(f"roadmap/{mode.value}_nodes", shown, color, NODE_SIZE_M))
    lines = []
    edges = np.asarray(getattr(roadmap, "edges", np.zeros((0, 2))), dtype=int).reshape(-1, 2)
    if show_edges and len(edges):
        lines.append(LinesItem("roadmap/edges", positions[edges[:, 0]], positions[edges[:, 1]], EDGE_COLOR))
    return points, lines


def segment_mode(mode_a: Mode, mode_b: Mode) -> Mode:
    """Mode of the path between two waypoints: flying if either end flies (take-off / landing)."""
    return Mode.FLY if Mode.FLY in (Mode(mode_a), Mode(mode_b)) else Mode.WALK


def path_items(waypoints: Sequence[Any]) -> list[TubeItem]:
    """The planned path, one tube per waypoint segment, coloured by mode."""
    tubes = []
    for i in range(len(waypoints) - 1):
        a = np.asarray(waypoints[i].position, dtype=float).reshape(3)
        b = np.asarray(waypoints[i + 1].position, dtype=float).reshape(3)
        if np.linalg.norm(b - a) < 1e-9:
            continue  # a transformation in place
        mode = segment_mode(waypoints[i].mode, waypoints[i + 1].mode)
        # lift the tube off the ground so it is not hidden in the floor
        lift = np.array([0.0, 0.0, PATH_RADIUS_M])
        tubes.append(TubeItem(f"path/segment_{i:03d}", a + lift, b + lift, PATH_RADIUS_M, PATH_COLOR[mode], mode))
    return tubes


def camera_for(experiment: Experiment, points_W: Sequence[np.ndarray] = ()) -> CameraSpec:
    """A camera looking down at about 45 degrees from the south-west, framing the world.

    ``points_W`` (path, robot) raise the framed height when they fly above every box.
    """
    lo = np.asarray(experiment.world.bounds.min, dtype=float)
    hi = np.asarray(experiment.world.bounds.max, dtype=float)
    tops = [b.center[2] + b.size[2] / 2 for b in experiment.world.boxes] + [float(p[2]) for p in points_W]
    z_top = max(tops + [lo[2] + 1.0])
    target = np.array([(lo[0] + hi[0]) / 2, (lo[1] + hi[1]) / 2, lo[2] + 0.3 * (z_top - lo[2])])
    half_xy = 0.5 * float(np.linalg.norm(hi[:2] - lo[:2]))
    radius = math.hypot(half_xy, 0.5 * (z_top - lo[2]))
    # meshcat's default vertical fov is 75 deg; the bounding sphere of a flat world is loose enough
    distance = radius / math.sin(math.radians(75.0 / 2.0))
    direction = np.array([-0.45, -0.75, 0.85])
    direction /= np.linalg.norm(direction)
    return CameraSpec(position_W=target + distance * direction, target_W=target)


def _geometry_for(experiment: Experiment, trajectory: Any) -> rb.RobotGeometry:
    if trajectory is None:
        return rb.geometry_from_config(experiment.robot)
    model = trajectory.get("model") if isinstance(trajectory, dict) else getattr(trajectory, "model", None)
    if model is None:
        model = getattr(experiment, "model", None)
    if model is None or not hasattr(model, "hips_m"):
        from mmplan.config_model import ModelConfig

        model = ModelConfig()
    return rb.geometry_from_model(model)


def _robot_frames(experiment: Experiment, result: Any, trajectory: Any, geom: rb.RobotGeometry) -> tuple[pb.RobotFrames, list[str]]:
    notes = []
    if trajectory is not None:
        return pb.trajectory_playback(trajectory, geom=geom), notes
    waypoints = tuple(getattr(result, "waypoints", ()) or ()) if result is not None else ()
    if waypoints:
        return pb.kinematic_playback(experiment, waypoints, geom), notes
    notes.append("no path to play: the robot stands at the start")
    s = experiment.start
    return pb.static_frame(np.asarray(s.position, dtype=float), s.yaw, s.mode, geom), notes


def build_scene(
    experiment: Experiment,
    result: Any = None,
    *,
    trajectory: Any = None,
    show_edges: bool = False,
    geometry: Optional[rb.RobotGeometry] = None,
) -> SceneSpec:
    """Decide every object of the scene (no meshcat involved).

    ``geometry`` overrides the drawn robot's dimensions.  Default: scaled to
    the experiment's collision boxes for the kinematic playback; for a
    simulated trajectory, the reduced-order model's hips and legs (the
    trajectory's ``model`` if it carries one, else the experiment's, else
    ``ModelConfig()``), so the drawn feet are where the simulation had them.
    """
    geom = geometry if geometry is not None else _geometry_for(experiment, trajectory)
    boxes = world_items(experiment)
    roadmap = getattr(result, "roadmap", None) if result is not None else None
    points, lines = roadmap_items(roadmap, show_edges)
    waypoints = tuple(getattr(result, "waypoints", ()) or ()) if result is not None else ()
    tubes = path_items(waypoints)
    spheres = [
        SphereItem("markers/start", np.asarray(experiment.start.position, dtype=float) + [0, 0, MARKER_RADIUS_M], MARKER_RADIUS_M, START_COLOR),
        SphereItem("markers/goal", np.asarray(experiment.goal.position, dtype=float) + [0, 0, MARKER_RADIUS_M], MARKER_RADIUS_M, GOAL_COLOR),
    ]
    frames, notes = _robot_frames(experiment, result, trajectory, geom)
    status = getattr(result, "status", None)
    if result is not None and status not in (None, "solved"):
        notes.insert(0, f"plan status {status}: no path drawn")
    camera = camera_for(experiment, [np.asarray(w.position, dtype=float) for w in waypoints] + list(frames.p_WB))
    energy = getattr(result, "energy_J", None)
    solved = status == "solved" and energy is not None and math.isfinite(float(energy))
    what = f"{float(energy):.0f} J path" if solved else ("no path" if result is not None else "world")
    return SceneSpec(
        title=f"mmplan: {experiment.name}, {what}" + (" (simulated)" if trajectory is not None else ""),
        boxes=tuple(boxes),
        points=tuple(points),
        lines=tuple(lines),
        tubes=tuple(tubes),
        spheres=tuple(spheres),
        camera=camera,
        robot=RobotSpec(geom, rb.part_shapes(geom), frames),
        notes=tuple(notes),
    )


def robot_base_transforms_W(frames: pb.RobotFrames) -> np.ndarray:
    """(T, 4, 4) poses T_WB of the body for every frame."""
    out = np.zeros((len(frames.t_s), 4, 4))
    for k in range(len(frames.t_s)):
        r, p, y = frames.rpy_WB[k]
        out[k] = rb.transform(rb.rot_rpy(float(r), float(p), float(y)), frames.p_WB[k])
    return out


# ---------------------------------------------------------------- meshcat side


def _cylinder_pose(start: np.ndarray, end: np.ndarray) -> np.ndarray:
    """Pose for a meshcat Cylinder (axis +y, centred) spanning start -> end."""
    axis = end - start
    y = axis / np.linalg.norm(axis)
    helper = np.array([0.0, 0.0, 1.0]) if abs(y[2]) < 0.9 else np.array([1.0, 0.0, 0.0])
    x = rb.cross3(y, helper)
    x /= np.linalg.norm(x)
    z = rb.cross3(x, y)
    return rb.transform(np.column_stack([x, y, z]), 0.5 * (start + end))


def _f32_3n(a: np.ndarray) -> np.ndarray:
    return np.ascontiguousarray(np.asarray(a, dtype=np.float32).T)


def _hex_rgb(color: int) -> np.ndarray:
    return np.array([(color >> 16) & 255, (color >> 8) & 255, color & 255], dtype=float) / 255.0


def draw_scene(vis: Any, spec: SceneSpec, *, autoplay: bool = True) -> None:
    """Send a scene to a meshcat Visualizer: world, roadmap, path, robot, animation, camera."""
    import meshcat.geometry as g
    import meshcat.transformations as tf
    from meshcat.animation import Animation

    root = vis[ROOT]
    vis["/Grid"].set_property("visible", False)  # meshcat's grid sits at the viewer origin, not ours
    vis["/Axes"].set_property("visible", False)
    vis["/Background"].set_property("top_color", [0.93, 0.95, 0.98])
    vis["/Background"].set_property("bottom_color", [0.70, 0.76, 0.84])
    # meshcat's point lights sit near the viewer origin with a 10 m range: light the scene from above instead
    vis["/Lights/AmbientLight/<object>"].set_property("intensity", 0.55)
    vis["/Lights/FillLight/<object>"].set_property("position", [-6.0, -10.0, 14.0])
    vis["/Lights/FillLight/<object>"].set_property("intensity", 0.45)
    root.set_transform(tf.translation_matrix([-float(c) for c in spec.camera.target_W]))

    for box in spec.boxes:
        node = root[box.name]
        node.set_object(g.Box([float(s) for s in box.size_m]), g.MeshLambertMaterial(color=box.color, opacity=box.opacity))
        node.set_transform(tf.translation_matrix([float(c) for c in box.center_W]))
    for pts in spec.points:
        colors = np.repeat(_hex_rgb(pts.color)[None, :], len(pts.positions_W), axis=0)
        root[pts.name].set_object(g.PointsGeometry(_f32_3n(pts.positions_W), color=_f32_3n(colors)), g.PointsMaterial(size=pts.size_m))
    for ln in spec.lines:
        seg = np.empty((2 * len(ln.starts_W), 3))
        seg[0::2], seg[1::2] = ln.starts_W, ln.ends_W
        root[ln.name].set_object(g.LineSegments(g.PointsGeometry(_f32_3n(seg)), g.LineBasicMaterial(color=ln.color, opacity=0.5)))
    for tube in spec.tubes:
        length = float(np.linalg.norm(tube.end_W - tube.start_W))
        node = root[tube.name]
        node.set_object(g.Cylinder(length, tube.radius_m), g.MeshBasicMaterial(color=tube.color))
        node.set_transform(_cylinder_pose(tube.start_W, tube.end_W))
    for sph in spec.spheres:
        node = root[sph.name]
        node.set_object(g.Sphere(sph.radius_m), g.MeshLambertMaterial(color=sph.color))
        node.set_transform(tf.translation_matrix([float(c) for c in sph.center_W]))

    _draw_robot(vis, root, spec.robot, autoplay=autoplay, g=g, Animation=Animation)

    # Camera: the "rotated" frame of meshcat's camera is y-up, so W (x, y, z) -> (x, z, -y).
    rel = spec.camera.position_W - spec.camera.target_W
    vis["/Cameras/default/rotated/<object>"].set_property("position", [float(rel[0]), float(rel[2]), float(-rel[1])])


def _draw_robot(vis: Any, root: Any, robot: RobotSpec, *, autoplay: bool, g: Any, Animation: Any) -> None:
    geom, frames = robot.geometry, robot.frames
    node = root["robot"]
    static_B = rb.static_part_transforms_B(geom)
    for part in robot.parts:
        if part.kind == "box":
            shape = g.Box(list(part.size_m))
        else:
            shape = g.Cylinder(part.size_m[1], part.size_m[0])
        material = g.MeshLambertMaterial(color=part.color, opacity=part.opacity)
        if part.name.startswith("base/"):
            node[part.name].set_object(shape, material)
            node[part.name].set_transform(static_B[part.name])
        else:
            node["legs"][part.name].set_object(shape, material)
    T_WB = robot_base_transforms_W(frames)
    legs0 = rb.leg_part_transforms_B(frames.q_legs[0], geom)
    node["base"].set_transform(T_WB[0])
    node["legs"].set_transform(T_WB[0])
    for name, T in legs0.items():
        node["legs"][name].set_transform(T)
    if len(frames.t_s) < 2:
        return
    anim = Animation(default_framerate=frames.fps)
    for k in range(len(frames.t_s)):
        with anim.at_frame(vis, k) as frame:
            f_root = frame[ROOT]["robot"]
            f_root["base"].set_transform(T_WB[k])
            f_root["legs"].set_transform(T_WB[k])
            for name, T in rb.leg_part_transforms_B(frames.q_legs[k], geom).items():
                f_root["legs"][name].set_transform(T)
    vis.set_animation(anim, play=autoplay, repetitions=1)


def standalone_page(html: str, spec: SceneSpec) -> str:
    """meshcat's static page with the scene's title and a colour key over the viewer (offline: inline CSS only)."""
    from html import escape

    rows = "".join(
        f'<div><span style="display:inline-block;width:12px;height:12px;margin-right:6px;vertical-align:middle;'
        f'background:#{color:06x};border:1px solid #555"></span>{escape(label)}</div>'
        for label, color in spec.legend()
    )
    key = (
        '<div id="mmplan-legend" style="position:fixed;left:10px;bottom:10px;z-index:10;padding:6px 9px;'
        "background:rgba(255,255,255,0.85);border-radius:4px;font:12px/1.5 sans-serif;color:#222\">"
        f"<div style=\"font-weight:bold\">{escape(spec.title)}</div>{rows}</div>"
    )
    page = html.replace("<title>MeshCat</title>", f"<title>{escape(spec.title)}</title>", 1)
    head, sep, tail = page.rpartition("</body>")
    return f"{head}{key}{sep}{tail}" if sep else page + key
