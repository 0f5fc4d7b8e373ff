"""Social-HM3D import on a synthetic split in exactly the Habitat layout, with generated houses."""

from __future__ import annotations

import gzip
import json
import math

import numpy as np
import pytest
from scipy import ndimage

pytest.importorskip("trimesh", reason="the [mesh] extra (trimesh) is not installed")
pytest.importorskip("embreex", reason="the [mesh] extra (embreex) is not installed")

from huma.errors import InputError  # noqa: E402
from huma.sim import mesh as M  # noqa: E402
from huma.sim.episodes import (  # noqa: E402
    episode_from_json,
    episode_to_json,
    habitat_quaternion_to_yaw,
    read_episode_file,
    yaw_to_habitat_quaternion,
)
from huma.sim.generate import EpisodeGenerator, GeneratorConfig  # noqa: E402
from huma.sim.habitat_import import SceneResolver, detect_quaternion_order, import_habitat, pure_yaw_order  # noqa: E402
from huma.sim.procgen import generate_layout  # noqa: E402
from huma.sim.scene import Scene  # noqa: E402

HOUSE = "hm3d/val/00001-abcDEFghi12/abcDEFghi12.basis.glb"
TOWER = "hm3d/val/00002-twoFLOORS99/twoFLOORS99.basis.glb"


def write_gz(path, data) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    with gzip.open(path, "wt", encoding="utf-8") as f:
        json.dump(data, f)


def habitat_records(layout, scene_id: str, n: int, seed: int, floor_y: float = 0.0) -> list[dict]:
    grid, origin = layout.rasterize()
    scene = Scene(grid, 0.05, origin, ceiling_height=layout.wall_height)
    gen = EpisodeGenerator(scene, scene_id, GeneratorConfig(distance_range=(2.0, 8.0), max_humans=2))
    rng = np.random.default_rng(seed)
    records = []
    for k in range(n):
        d = episode_to_json(gen.episode(rng, str(k)))
        d["scene_id"] = "data/scene_datasets/" + scene_id
        for p in [d["start_position"], d["goals"][0]["position"]]:
            p[1] = floor_y
        d["goals"][0]["radius"] = 0.2
        records.append(d)
    return records


@pytest.fixture(scope="module")
def dataset(tmp_path_factory):
    """scene_datasets/hm3d/val/... meshes (y-up .glb) and social-hm3d/val/{val.json.gz, content/}."""
    root = tmp_path_factory.mktemp("habitat")
    house = generate_layout(3, "home")
    v, f = M.extrude_layout(house)
    M.write_mesh(v, f, root / "scene_datasets" / HOUSE.replace(".basis", ""))
    tower = generate_layout(4, "home")
    tv, tf = M.extrude_layout(tower)
    M.write_mesh(np.vstack([tv, tv + [0, 0, 3.0]]), np.vstack([tf, tf + len(tv)]),
                 root / "scene_datasets" / TOWER)
    split = root / "social-hm3d" / "val"
    write_gz(split / "val.json.gz", {"episodes": []})
    house_eps = habitat_records(house, HOUSE, 6, seed=0)
    bad = [dict(house_eps[0], episode_id="no-goal"), dict(house_eps[1], episode_id="lost-scene"),
           json.loads(json.dumps(house_eps[2])), json.loads(json.dumps(house_eps[3]))]
    del bad[0]["goals"]
    bad[1]["scene_id"] = "hm3d/val/00009-missing/missing.basis.glb"
    bad[2]["episode_id"] = "far-off"
    bad[2]["start_position"] = [-5.0, 0.0, 5.0]  # outside the house
    bad[3]["episode_id"] = "human-off"
    bad[3]["info"]["human_num"] = 1
    bad[3]["info"]["human_0_waypoint_0_position"] = bad[3]["start_position"]
    bad[3]["info"]["human_0_waypoint_0_rotation"] = 0.0
    bad[3]["info"]["human_0_waypoint_1_position"] = [-5.0, 0.0, 5.0]
    grid, origin = house.rasterize()
    nav = Scene(grid, 0.05, origin).navigable
    rim = np.argwhere(ndimage.binary_dilation(nav) & ~nav)[0]  # one cell off the navigable area
    near = json.loads(json.dumps(house_eps[4]))
    near["episode_id"] = "near-off"
    x, y = origin[0] + (rim[1] + 0.5) * 0.05, origin[1] + (rim[0] + 0.5) * 0.05
    near["start_position"] = [x, 0.0, -y]
    bad.append(near)
    write_gz(split / "content" / "abcDEFghi12.json.gz", {"episodes": house_eps + bad})
    upper = habitat_records(tower, TOWER, 3, seed=1, floor_y=3.0)
    for d in upper:  # this file stores w first
        x, y, z, w = d["start_rotation"]
        d["start_rotation"] = [w, x, y, z]
    write_gz(split / "content" / "twoFLOORS99.json.gz", {"episodes": upper})
    return root, split, house_eps, upper


@pytest.mark.parametrize("yaw", [0.0, 0.7, -2.5, math.pi / 2])
def test_quaternion_orders_decode_to_the_same_yaw(yaw):
    x, y, z, w = yaw_to_habitat_quaternion(yaw)
    assert pure_yaw_order([x, y, z, w]) == "xyzw"
    assert habitat_quaternion_to_yaw([x, y, z, w], "xyzw") == pytest.approx(yaw)
    if abs(y) > 1e-3 and abs(w) > 1e-3:
        assert pure_yaw_order([w, x, y, z]) == "wxyz"
    assert habitat_quaternion_to_yaw([w, x, y, z], "wxyz") == pytest.approx(yaw)


def test_falcon_reading_of_xyzw_gives_pi():
    """Quirk 4: ``2·atan2(|q_xyz|, q0)`` on an xyzw pure-yaw quaternion is π whatever the yaw."""
    for yaw in (0.3, 1.2, -0.8):
        q = yaw_to_habitat_quaternion(yaw)
        assert 2 * math.atan2(np.linalg.norm(q[1:]), q[0]) == pytest.approx(math.pi)


def test_mixed_orders_in_one_file_fail():
    rec = [{"start_rotation": [0, 0.6, 0, 0.8]}, {"start_rotation": [0.8, 0, 0.6, 0]}]
    with pytest.raises(InputError, match="one quaternion order"):
        detect_quaternion_order(rec, "f.json.gz")


def test_resolver_strips_prefixes_and_prefers_plain_glb(dataset):
    root, *_ = dataset
    r = SceneResolver(root / "scene_datasets")
    assert r.resolve("data/scene_datasets/" + HOUSE).name == "abcDEFghi12.glb"
    assert r.resolve("elsewhere/twoFLOORS99.basis.glb").name == "twoFLOORS99.basis.glb"
    assert r.resolve("hm3d/val/00009-missing/missing.basis.glb") is None


def test_import_synthetic_split(dataset, tmp_path):
    root, split, house_eps, upper = dataset
    out = tmp_path / "imported.json.gz"
    report = import_habitat(split, root / "scene_datasets", out)
    skipped = dict(report.skipped)
    assert set(skipped) == {"abcDEFghi12/no-goal", "missing/lost-scene", "abcDEFghi12/far-off",
                            "abcDEFghi12/human-off"}  # its person would stand still outside the house
    assert "human_0_waypoint_1_position' must be inside the map" in skipped["abcDEFghi12/human-off"]
    assert "goals" in skipped["abcDEFghi12/no-goal"] and "not found" in skipped["missing/lost-scene"]
    assert "start_position outside the scene" in skipped["abcDEFghi12/far-off"]
    assert ("abcDEFghi12/human-off", "human_0_waypoint_1") in report.human_off
    (moved,) = report.moved
    assert moved[:2] == ("abcDEFghi12/near-off", "start_position") and moved[2] == pytest.approx(0.05)
    orders = {k.split("/")[-1]: v for k, v in report.quaternion_orders.items()}
    assert orders["abcDEFghi12.json.gz"] == "xyzw" and orders["twoFLOORS99.json.gz"] == "wxyz"

    loaded = {e.episode_id: e for e in read_episode_file(out)}
    assert len(loaded) == len(house_eps) + 1 + len(upper)
    for d in house_eps:
        ep = loaded[f"abcDEFghi12/{d['episode_id']}"]
        want = episode_from_json(d, "x")
        assert ep.start_yaw == pytest.approx(want.start_yaw)
        np.testing.assert_allclose(ep.start_position, want.start_position, atol=0.21)
        assert not ep.scene_id.count("#floor")  # one floor: a plain mesh path
    for d in upper:
        ep = loaded[f"twoFLOORS99/{d['episode_id']}"]
        x, y, z, w = d["start_rotation"][1], d["start_rotation"][2], d["start_rotation"][3], d["start_rotation"][0]
        assert ep.start_yaw == pytest.approx(habitat_quaternion_to_yaw([x, y, z, w], "xyzw"))
        assert ep.scene_id.endswith("#floor=3.000")
        scene = M.load_mesh_scene(ep.scene_id)
        assert scene.is_navigable(ep.start_position) and scene.is_navigable(ep.goal_position)
        assert math.isfinite(ep.geodesic_distance)


def test_imported_episode_runs_in_the_world(dataset, tmp_path):
    from huma.actions import Action
    from huma.sim.scenes import load_scene
    from huma.sim.world import World

    root, split, *_ = dataset
    out = tmp_path / "one.json.gz"
    import_habitat(split / "content" / "abcDEFghi12.json.gz", root / "scene_datasets", out)
    ep = read_episode_file(out)[0]
    scene = load_scene(ep.scene_id)  # a plain .glb path goes through the lead's mesh hook
    world = World(scene, ep, seed=0)
    world.step(Action.FORWARD)
    assert world.observe()["depth"].shape == (128, 128, 1)


def test_missing_split_is_a_clear_error(tmp_path):
    (tmp_path / "scenes").mkdir()
    with pytest.raises(InputError, match="does not exist"):
        import_habitat(tmp_path / "nope", tmp_path / "scenes")


def test_import_habitat_command(dataset, tmp_path, capsys):
    import argparse

    from huma.cli.pedestrians import add_import_habitat

    root, split, *_ = dataset
    parser = argparse.ArgumentParser(prog="huma")
    add_import_habitat(parser.add_subparsers(dest="episodes_command"))
    out = tmp_path / "val.json.gz"
    args = parser.parse_args(["import-habitat", "--episodes", str(split), "--scenes", str(root / "scene_datasets"),
                              "--out", str(out)])
    assert args.func(args) == 0
    text = capsys.readouterr().out
    assert "skipped 4" in text and "start_rotation order wxyz" in text and "moved onto the grid: 1" in text
    report = json.loads((tmp_path / "val_import_report.json").read_text())
    assert "abcDEFghi12/far-off" in [eid for eid, _ in report["skipped"]]
    assert len(read_episode_file(out)) == len(report["imported"])
