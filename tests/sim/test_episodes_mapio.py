import gzip
import json
import math

import numpy as np
import pytest
from PIL import Image

from huma.errors import InputError
from huma.sim.episodes import (
    Episode, HumanSpec, habitat_quaternion_to_yaw, read_episode_file, save_episodes, yaw_to_habitat_quaternion,
)
from huma.sim.generate import EpisodeGenerator, GeneratorConfig, humans_for_area
from huma.sim.mapio import read_ros_map, write_ros_map
from tests.conftest import box_room


def _write_map(tmp_path, pixels, **meta):
    Image.fromarray(pixels).save(tmp_path / "m.pgm")
    base = {"image": "m.pgm", "resolution": 0.1, "origin": [-1.0, 2.0, 0.0], "negate": 0,
            "occupied_thresh": 0.65, "free_thresh": 0.196}
    base.update(meta)
    import yaml

    (tmp_path / "m.yaml").write_text(yaml.safe_dump(base))
    return tmp_path / "m.yaml"


def test_read_generated_pgm(tmp_path):
    px = np.full((20, 30), 254, np.uint8)
    px[0, :] = 0  # top row of the image = max y
    px[:, 0] = 205  # unknown column
    scene = read_ros_map(_write_map(tmp_path, px))
    assert scene.resolution == 0.1 and scene.origin == (-1.0, 2.0)
    assert scene.shape == (20, 30)
    assert scene.height[-1, 5] > 0 and scene.height[0, 5] == 0  # flipped: image top is the last row
    assert (scene.height[:, 0] > 0).all()  # unknown is not navigable


def test_negate_and_raw_modes(tmp_path):
    px = np.full((10, 10), 0, np.uint8)
    px[5, 5] = 254
    scene = read_ros_map(_write_map(tmp_path, px, negate=1))
    assert scene.free.sum() == 99  # negated: 0 is free
    raw = np.full((10, 10), 0, np.uint8)
    raw[2, 2] = 100
    scene = read_ros_map(_write_map(tmp_path, raw, mode="raw"))
    assert scene.free.sum() == 99


@pytest.mark.parametrize("meta, field", [
    ({"resolution": "abc"}, "resolution"),
    ({"origin": [0, 0]}, "origin"),
    ({"mode": "fancy"}, "mode"),
    ({"image": "missing.pgm"}, "image"),
])
def test_bad_map_yaml_names_the_field(tmp_path, meta, field):
    path = _write_map(tmp_path, np.full((10, 10), 254, np.uint8), **meta)
    with pytest.raises(InputError, match=f"field '{field}'"):
        read_ros_map(path)


def test_malformed_yaml_and_image(tmp_path):
    (tmp_path / "bad.yaml").write_text("image: [unclosed")
    with pytest.raises(InputError, match="not valid YAML"):
        read_ros_map(tmp_path / "bad.yaml")
    path = _write_map(tmp_path, np.full((10, 10), 254, np.uint8))
    (tmp_path / "m.pgm").write_bytes(b"not an image")
    with pytest.raises(InputError, match="not a readable"):
        read_ros_map(path)


def test_write_then_read_round_trip(tmp_path):
    scene = box_room()
    scene.height[30:40, 30:40] = 0.75
    back = read_ros_map(write_ros_map(scene, tmp_path / "out.yaml"))
    assert back.shape == scene.shape and back.origin == scene.origin
    assert np.array_equal(back.height > 0, scene.height > 0)


def test_shared_real_maps(shared_dir):
    for name in ("aws_small_house", "nav2_depot", "nav2_tb3_sandbox"):
        scene = read_ros_map(shared_dir / "data" / "maps" / f"{name}.yaml")
        assert scene.navigable.sum() > 1000
        ep = EpisodeGenerator(scene, name).episode(np.random.default_rng(0), "0")
        assert scene.is_navigable(ep.start_position) and scene.is_navigable(ep.goal_position)


def test_quaternion_round_trip():
    for yaw in (-3.0, -1.0, 0.0, 0.5, 2.0):
        q = yaw_to_habitat_quaternion(yaw)
        assert math.isclose(habitat_quaternion_to_yaw(q), yaw, abs_tol=1e-9)
        wxyz = [q[3], q[0], q[1], q[2]]
        assert math.isclose(habitat_quaternion_to_yaw(wxyz, order="wxyz"), yaw, abs_tol=1e-9)


def test_episode_round_trip(tmp_path):
    ep = Episode("1", "procgen:home:3", (1.0, 2.0), 0.3, (4.0, -1.0), 5.5,
                 (HumanSpec((2.0, 2.0), 1.0, ((3.0, 3.0), (0.0, 1.0))),), {"scene_hash": "abc"})
    path = save_episodes([ep], tmp_path / "e.json.gz")
    back = read_episode_file(path)[0]
    assert back.episode_id == "1" and back.scene_id == ep.scene_id
    assert np.allclose(back.start_position, ep.start_position) and math.isclose(back.start_yaw, 0.3)
    assert back.humans[0].waypoints == ep.humans[0].waypoints
    assert math.isclose(back.humans[0].start_yaw, 1.0)
    assert back.extra["scene_hash"] == "abc"
    raw = json.loads(gzip.open(path).read())["episodes"][0]
    assert raw["info"]["human_num"] == 1 and "human_0_waypoint_2_position" in raw["info"]


@pytest.mark.parametrize("mutate, field", [
    (lambda d: d.pop("scene_id"), "scene_id"),
    (lambda d: d.__setitem__("start_position", [1, "x", 0]), "start_position"),
    (lambda d: d["info"].__setitem__("human_num", 2), "human_1_waypoint_0_position"),
    (lambda d: d.__setitem__("goals", []), "goals"),
])
def test_loader_validates_fields(tmp_path, mutate, field):
    ep = Episode("1", "procgen:home:3", (1.0, 2.0), 0.0, (4.0, -1.0), 5.5, (HumanSpec((2.0, 2.0), 1.0, ((3.0, 3.0),)),))
    from huma.sim.episodes import episode_to_json

    d = episode_to_json(ep)
    mutate(d)
    (tmp_path / "e.json").write_text(json.dumps({"episodes": [d]}))
    with pytest.raises(InputError, match=field):
        read_episode_file(tmp_path / "e.json")


def test_generator_follows_rules():
    scene = box_room(12.0, 10.0)
    gen = EpisodeGenerator(scene, "box", GeneratorConfig(distance_range=(2.0, 6.0)))
    rng = np.random.default_rng(0)
    for k in range(5):
        ep = gen.episode(rng, str(k))
        assert 2.0 <= ep.geodesic_distance <= 6.0
        assert ep.human_num == min(humans_for_area(scene.navigable_area), 6)
        for h in ep.humans:
            assert np.hypot(*(np.array(h.start) - ep.start_position)) >= 2.5
            assert len(h.waypoints) == 2
    assert humans_for_area(15) == 1 and humans_for_area(99) == 5 and humans_for_area(150) == 6


def test_map_episode_crowd_does_not_depend_on_the_episode_files_folder(tmp_path):
    """The same map episodes saved in two folders give the same world (the seed keys the map by name)."""
    from dataclasses import replace

    from huma.actions import Action
    from huma.sim.env import SocialNavEnv
    from huma.sim.episodes import relative_scene_id

    (tmp_path / "maps").mkdir()
    map_path = _write_map(tmp_path / "maps", np.full((80, 80), 254, np.uint8))
    scene = read_ros_map(map_path)
    ep = EpisodeGenerator(scene, str(map_path), GeneratorConfig(max_humans=3)).episode(np.random.default_rng(3), "0")
    worlds = []
    for out in (tmp_path / "a" / "e.json.gz", tmp_path / "b" / "c" / "e.json.gz"):
        save_episodes([replace(ep, scene_id=relative_scene_id(str(map_path), out))], out)
        env = SocialNavEnv(read_episode_file(out), seed=0)
        _, info = env.reset()
        for _ in range(8):
            info = env.step(Action.FORWARD)[4]
        worlds.append(info["human_positions"])
    assert worlds[0].shape[0] > 0 and np.allclose(worlds[0], worlds[1])


def test_a_map_too_small_or_not_utf8_is_one_clear_line(tmp_path):
    with pytest.raises(InputError, match=r"m.pgm: must be at least 3x3 pixels, got 1x1"):
        read_ros_map(_write_map(tmp_path, np.full((1, 1), 254, np.uint8)))
    (tmp_path / "latin1.yaml").write_bytes("image: m.pgm\nresolution: 0.1 # r\xe9solution\n".encode("latin-1"))
    with pytest.raises(InputError, match=r"latin1.yaml: is not UTF-8 text"):
        read_ros_map(tmp_path / "latin1.yaml")


@pytest.mark.parametrize("meta, field", [
    ({"resolution": float("inf")}, "resolution"),
    ({"resolution": 1e-9}, "resolution"),
    ({"origin": [float("nan"), 0.0, 0.0]}, "origin"),
    ({"origin": [0.0, float("inf"), 0.0]}, "origin"),
])
def test_non_finite_or_absurd_map_geometry_names_the_field(tmp_path, meta, field):
    path = _write_map(tmp_path, np.full((10, 10), 254, np.uint8), **meta)
    with pytest.raises(InputError, match=f"field '{field}'"):
        read_ros_map(path)


def _episode_doc(**changes):
    from huma.sim.episodes import episode_to_json

    ep = Episode("1", "procgen:home:3", (1.0, 2.0), 0.0, (4.0, -1.0), 5.5, (HumanSpec((2.0, 2.0), 1.0, ((3.0, 3.0),)),))
    return {**episode_to_json(ep), **changes}


def test_a_corrupted_gzip_body_and_a_nan_rotation_are_one_clear_line(tmp_path):
    good = gzip.compress(json.dumps({"episodes": [_episode_doc()]}).encode())
    bad = tmp_path / "bad.json.gz"
    bad.write_bytes(good[:20] + bytes(b ^ 0x5A for b in good[20:-8]) + good[-8:])  # header intact, body garbage
    with pytest.raises(InputError, match=r"bad.json.gz: is not a readable \(gzipped\) JSON file"):
        read_episode_file(bad)
    (tmp_path / "nan.json").write_text(json.dumps({"episodes": [_episode_doc(start_rotation=[0, float("nan"), 0, 1])]}))
    with pytest.raises(InputError, match="field 'start_rotation' must be a quaternion of four finite numbers"):
        read_episode_file(tmp_path / "nan.json")


def test_a_human_waypoint_off_the_map_is_refused(room, crossing_episode):
    from dataclasses import replace

    from huma.sim.generate import check_episode

    check_episode(room, crossing_episode)
    person = replace(crossing_episode.humans[0], waypoints=((1.0, 3.0), (80.0, 3.0)))
    with pytest.raises(InputError, match=r"field 'info.human_0_waypoint_2_position' must be inside the map"):
        check_episode(room, replace(crossing_episode, humans=(person,)))


def test_a_negative_or_zero_limit_is_refused():
    from huma.errors import HumaError
    from huma.sim.sets import load_episode_set

    assert len(load_episode_set("smoke", limit=2)) == 2
    for limit in (-1, 0):
        with pytest.raises(HumaError, match=f"--limit must be >= 1, got {limit}"):
            load_episode_set("smoke", limit=limit)


def test_an_explicit_distance_on_a_disconnected_map_is_honoured_or_refused_with_the_reason(tmp_path, capsys):
    from huma.cli.main import main
    from huma.sim.episodes import read_episode_file

    from huma.sim.scene import Scene

    height = np.zeros((60, 300), np.float32)  # a 6 x 3 m room and a 3 x 3 m one behind 6 m of wall
    height[[0, -1], :] = height[:, [0, -1]] = 2.6
    height[:, 120:240] = 2.6
    yaml_path = write_ros_map(Scene(height, 0.05, (0.0, 0.0), name="islands"), tmp_path / "islands.yaml")
    args = ["episodes", "generate", "--map", str(yaml_path), "--num", "2", "--humans", "0"]
    assert main([*args, "--distance", "8", "12", "--out", str(tmp_path / "far.json.gz")]) == 2
    err = capsys.readouterr().err
    assert "could not find a start and goal 8-12 m apart" in err and "2 separate areas" in err
    assert main([*args, "--distance", "2", "4", "--out", str(tmp_path / "near.json.gz")]) == 0
    assert all(2 <= e.geodesic_distance <= 4 for e in read_episode_file(tmp_path / "near.json.gz"))
