"""Import Social-HM3D / Social-MP3D episodes (Habitat PointNav-v1 splits) to run on huma.

A split is ``{split}.json.gz`` (often ``{"episodes": []}``) plus ``content/{scene}.json.gz`` with
the episodes (Habitat's layout). Each episode's ``scene_id`` (``hm3d/val/00800-X/X.basis.glb``,
``mp3d/X/X.glb``, possibly prefixed ``data/scene_datasets/``) is resolved under the scene
dataset folder: the id as given, then with leading folders dropped one by one, each time
preferring a plain ``.glb`` over ``.basis.glb`` (trimesh reads the geometry of both; huma never
needs the Basis textures), and last by file name anywhere below the folder.

Coordinates: huma (x, y) = Habitat (x, -z) (``huma.sim.episodes``), and meshes are read y-up
with the same mapping (``huma.sim.mesh``), so episode points and scene geometry agree. A scene
with several floors is sliced at the floor nearest to the episode's start height (Habitat y),
named by the scene id ``mesh#floor=Z``.

Start yaw: ``start_rotation`` is a rotation about +y. Habitat writes quaternions as
``[x, y, z, w]`` (``quaternion_from_coeff``), so a pure yaw is ``[0, sin(φ/2), 0, cos(φ/2)]``;
a ``[w, x, y, z]`` file has the zeros in places 1 and 3. ``quaternion_order="auto"`` reads the
order off those zeros for the whole file (and fails on a mix), then decodes
``huma yaw = φ + π/2`` with ``habitat_quaternion_to_yaw``; the order found is reported.
(Falcon's code reads ``q[0]`` as w: on an ``xyzw`` file it gets π for every start; docs/realism.md.)

Checks: every start, goal and human waypoint is tested against the sliced navigable area.
A start or goal off it by at most ``snap_m`` moves to the nearest navigable cell centre; farther
off, the episode is skipped. Human points off the human-navigable area are reported and kept
(that person stops where the grid ends), unless a person starts off the free floor: an episode
that fails the check ``huma eval`` runs first (``huma.sim.generate.check_episode``) is skipped.
Malformed episodes and unresolved scenes are skipped.
Everything is counted in the report, with the episode ids.
"""

from __future__ import annotations

import gzip
import json
import math
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np
from scipy import ndimage

from huma.errors import HumaError, InputError
from huma.sim.episodes import Episode, episode_from_json, save_episodes
from huma.sim.generate import check_episode as preflight

PURE_YAW_TOLERANCE = 1e-4


@dataclass
class ImportReport:
    """What the import did, episode by episode (ids, not counts only)."""

    episodes: list[Episode] = field(default_factory=list)
    skipped: list[tuple[str, str]] = field(default_factory=list)  # (episode id, reason)
    moved: list[tuple[str, str, float]] = field(default_factory=list)  # (episode id, point, metres)
    human_off: list[tuple[str, str]] = field(default_factory=list)  # (episode id, point)
    quaternion_orders: dict[str, str] = field(default_factory=dict)  # file -> order

    def summary_lines(self, examples: int = 5) -> list[str]:
        lines = [f"imported {len(self.episodes)} episodes, skipped {len(self.skipped)}"]
        for file, order in self.quaternion_orders.items():
            lines.append(f"  {file}: start_rotation order {order}")
        for title, items in (("skipped", self.skipped), ("start/goal moved onto the grid", self.moved),
                             ("human points off the navigable area", self.human_off)):
            if items:
                shown = "; ".join(" ".join(str(v if not isinstance(v, float) else f"{v:.2f} m") for v in it)
                                  for it in items[:examples])
                more = f" (+{len(items) - examples} more)" if len(items) > examples else ""
                lines.append(f"  {title}: {len(items)}: {shown}{more}")
        return lines

    def to_json(self) -> dict:
        return {"imported": [e.episode_id for e in self.episodes], "skipped": self.skipped, "moved": self.moved,
                "human_off": self.human_off, "quaternion_orders": self.quaternion_orders}


# ------------------------------------------------------------------ files
def split_files(episodes: str | Path) -> list[Path]:
    """The split file and its ``content/*.json.gz`` files (a folder, a split file or one content file)."""
    p = Path(episodes)
    if p.is_dir():
        tops = sorted(p.glob("*.json.gz")) + sorted(p.glob("*.json"))
        content = sorted((p / "content").glob("*.json.gz")) if (p / "content").is_dir() else []
    elif p.is_file():
        tops = [p]
        content = sorted((p.parent / "content").glob("*.json.gz")) if p.parent.name != "content" else []
    else:
        raise InputError(str(p), None, "does not exist (expected a split folder or a {split}.json.gz file)")
    files = tops + [c for c in content if c not in tops]
    if not files:
        raise InputError(str(p), None, "holds no {split}.json.gz or content/*.json.gz episode files")
    return files


def read_raw_episodes(path: Path) -> list[dict]:
    try:
        with gzip.open(path, "rt", encoding="utf-8") if path.suffix == ".gz" else path.open() as f:
            data = json.load(f)
    except (OSError, EOFError, UnicodeDecodeError):
        raise InputError(str(path), None, "is not a readable (gzipped) JSON file") from None
    except json.JSONDecodeError as exc:
        raise InputError(str(path), None, f"is not valid JSON (line {exc.lineno})") from None
    if not isinstance(data, dict) or not isinstance(data.get("episodes"), list):
        raise InputError(str(path), "episodes", "a list (PointNav-v1 layout: {\"episodes\": [...]})")
    return data["episodes"]


# ------------------------------------------------------------------ quaternions
def pure_yaw_order(q) -> str | None:
    """'xyzw' or 'wxyz' when ``q`` is a unit rotation about +y in that order, else None."""
    if not isinstance(q, (list, tuple)) or len(q) != 4:
        return None
    try:
        q = np.asarray(q, dtype=float)
    except (TypeError, ValueError):
        return None
    if not np.isfinite(q).all() or abs(np.linalg.norm(q) - 1.0) > 1e-3:
        return None
    tol = PURE_YAW_TOLERANCE
    if abs(q[0]) < tol and abs(q[2]) < tol:
        return "xyzw"
    if abs(q[1]) < tol and abs(q[3]) < tol:
        return "wxyz"
    return None


def detect_quaternion_order(raw: list[dict], source: str) -> str:
    """The one order in which every ``start_rotation`` of a file is a pure yaw about +y."""
    votes: dict[str, int] = {}
    for d in raw:
        order = pure_yaw_order(d.get("start_rotation")) if isinstance(d, dict) else None
        if order:
            votes[order] = votes.get(order, 0) + 1
    if len(votes) > 1:
        raise InputError(source, "start_rotation", "in one quaternion order for the whole file",
                         f"{votes.get('xyzw', 0)} xyzw and {votes.get('wxyz', 0)} wxyz")
    return next(iter(votes), "xyzw")


# ------------------------------------------------------------------ scenes
class SceneResolver:
    """Maps Habitat ``scene_id`` strings to mesh files under a scene dataset folder."""

    def __init__(self, scenes_dir: str | Path):
        self.root = Path(scenes_dir)
        if not self.root.is_dir():
            raise InputError(str(self.root), None, "is not a folder (expected the scene dataset folder)")
        self._by_name: dict[str, list[Path]] | None = None

    def resolve(self, scene_id: str) -> Path | None:
        parts = Path(scene_id).parts
        for k in range(len(parts)):
            for candidate in _variants(self.root.joinpath(*parts[k:])):
                if candidate.is_file():
                    return candidate
        if self._by_name is None:
            self._by_name = {}
            for f in sorted(self.root.rglob("*")):
                if f.suffix.lower() in (".glb", ".gltf", ".obj", ".ply"):
                    self._by_name.setdefault(f.name, []).append(f)
        for name in [c.name for c in _variants(Path(parts[-1]))]:
            if name in self._by_name:
                return self._by_name[name][0]
        return None


def _variants(path: Path) -> list[Path]:
    """``X.basis.glb`` -> [X.glb, X.basis.glb]; ``X.glb`` -> [X.glb, X.basis.glb]."""
    name = path.name
    if name.endswith(".basis.glb"):
        return [path.with_name(name[: -len(".basis.glb")] + ".glb"), path]
    if name.endswith(".glb"):
        return [path, path.with_name(name[: -len(".glb")] + ".basis.glb")]
    return [path]


# ------------------------------------------------------------------ checks
def nearest_navigable(scene, xy, mask=None) -> tuple[np.ndarray, float]:
    """The nearest navigable cell centre to ``xy`` and its distance (inf when none)."""
    mask = scene.navigable if mask is None else mask
    key = ("nearest_index", id(mask))
    if key not in scene._fields:
        _, idx = ndimage.distance_transform_edt(~mask, return_indices=True)
        scene._fields[key] = idx
    idx = scene._fields[key]
    i, j = scene.world_to_cell(xy)
    rows, cols = mask.shape
    if not (0 <= i < rows and 0 <= j < cols):
        return np.asarray(xy, dtype=float), math.inf
    ci, cj = idx[0][i, j], idx[1][i, j]
    if not mask[ci, cj]:
        return np.asarray(xy, dtype=float), math.inf
    p = scene.cell_to_world(ci, cj)
    return p, float(np.hypot(*(p - np.asarray(xy))))


def check_episode(ep: Episode, scene, snap_m: float, report: ImportReport) -> Episode | None:
    """Move a slightly-off start/goal onto the grid, skip a far-off one, report off human points."""
    fixed = {}
    for name in ("start_position", "goal_position"):
        xy = getattr(ep, name)
        if scene.is_navigable(xy):
            continue
        p, d = nearest_navigable(scene, xy)
        if d > snap_m:
            where = f"{d:.2f} m off the navigable area (> {snap_m} m)" if math.isfinite(d) else "outside the scene"
            report.skipped.append((ep.episode_id, f"{name} {where}"))
            return None
        fixed[name] = (float(p[0]), float(p[1]))
        report.moved.append((ep.episode_id, name, d))
    if fixed:
        ep = replace(ep, **fixed)
    mask = scene.human_navigable
    for i, h in enumerate(ep.humans):
        for k, xy in enumerate((h.start, *h.waypoints)):
            if not scene.is_navigable(xy, mask):
                report.human_off.append((ep.episode_id, f"human_{i}_waypoint_{k}"))
    try:  # the check ``huma eval`` runs before any episode: what passes here runs there
        preflight(scene, ep, source="sliced grid:")
    except InputError as exc:
        report.skipped.append((ep.episode_id, str(exc)))
        return None
    geo = scene.geodesic_distance(ep.start_position, ep.goal_position)
    extra = {**ep.extra, "habitat_geodesic_distance": ep.geodesic_distance}
    return replace(ep, geodesic_distance=float(geo), extra=extra)


# ------------------------------------------------------------------ the import
def import_habitat(episodes: str | Path, scenes_dir: str | Path, out: str | Path | None = None,
                   quaternion_order: str = "auto", snap_m: float = 0.2, mesh_config=None) -> ImportReport:
    """Read a Social-HM3D/MP3D split, resolve and slice its scenes, check and convert every episode."""
    from huma.sim.mesh import MeshConfig, find_floors, load_mesh_scene, mesh_scene_id, read_triangles

    if quaternion_order not in ("auto", "xyzw", "wxyz"):
        raise HumaError(f"quaternion order must be auto, xyzw or wxyz; got {quaternion_order!r}")
    mesh_config = mesh_config or MeshConfig()
    resolver = SceneResolver(scenes_dir)
    report = ImportReport()
    floors: dict[Path, list[float]] = {}
    scenes: dict[str, object] = {}
    seen: set[str] = set()
    for path in split_files(episodes):
        raw = read_raw_episodes(path)
        if not raw:
            continue
        order = detect_quaternion_order(raw, str(path)) if quaternion_order == "auto" else quaternion_order
        report.quaternion_orders[str(path)] = order
        for d in raw:
            eid = str(d.get("episode_id")) if isinstance(d, dict) else "?"
            sid = d.get("scene_id") if isinstance(d, dict) else None
            # imported id: the scene's name and the episode id, unique across a split's scenes
            eid = f"{Path(sid).name.split('.')[0]}/{eid}" if isinstance(sid, str) and sid else eid
            if eid in seen:
                continue
            seen.add(eid)
            try:
                ep = replace(episode_from_json(d, str(path), quaternion_order=order), episode_id=eid)
            except InputError as exc:
                report.skipped.append((eid, str(exc)))
                continue
            if pure_yaw_order(d["start_rotation"]) is None:
                report.skipped.append((eid, f"start_rotation {d['start_rotation']} is not a unit rotation about +y"))
                continue
            mesh = resolver.resolve(ep.scene_id)
            if mesh is None:
                report.skipped.append((eid, f"scene_id {ep.scene_id!r} not found under {resolver.root}"))
                continue
            try:
                if mesh not in floors:
                    v, f = read_triangles(mesh, mesh_config.up)
                    floors[mesh] = find_floors(v, f, mesh_config, str(mesh))[0]
                start_height = float(d["start_position"][1])
                floor = min(floors[mesh], key=lambda z: abs(z - start_height))
                scene_id = mesh_scene_id(mesh.resolve(), floor if len(floors[mesh]) > 1 else None)
                if scene_id not in scenes:
                    scenes[scene_id] = load_mesh_scene(scene_id, mesh_config)
            except InputError as exc:
                report.skipped.append((eid, str(exc)))
                continue
            checked = check_episode(replace(ep, scene_id=scene_id), scenes[scene_id], snap_m, report)
            if checked is not None:
                report.episodes.append(checked)
    if out is not None and report.episodes:
        save_episodes(report.episodes, out)
    return report

