"""Building-scale resets: windowed goal fields, the A* scratch, the clearance transform, the grid cache."""

import numpy as np
import pytest
from scipy import ndimage

from huma.actions import Action
from huma.sim import geodesic
from huma.sim.config import WorldConfig
from huma.sim.episodes import Episode
from huma.sim.gridcache import GridCacheConfig, attach_cached_grids, cache_path
from huma.sim.gridtransforms import squared_distance_to_false
from huma.sim.scene import Scene
from huma.sim.world import World


def maze(rows: int = 120, cols: int = 160, seed: int = 0) -> Scene:
    """Walls with gaps in a bordered box: long detours, so windows and reaches matter."""
    rng = np.random.default_rng(seed)
    height = np.zeros((rows, cols), np.float32)
    height[[0, -1], :] = height[:, [0, -1]] = 2.6
    for j in range(20, cols - 10, 25):
        height[:, j:j + 2] = 2.6
        gap = rng.integers(5, rows - 20)
        height[gap:gap + 14, j:j + 2] = 0.0
    height[rng.random((rows, cols)) < 0.0005] = 0.8  # furniture specks
    return Scene(height=height, resolution=0.05, origin=(-1.0, 2.0), name="maze")


@pytest.mark.parametrize("reach", [0.5, 2.0, 4.5])
def test_a_windowed_field_is_the_whole_field_where_finite_and_inf_beyond_its_reach(reach):
    scene = maze()
    goal = scene.sample_navigable(np.random.default_rng(1))
    whole = geodesic.distance_field(scene.navigable, scene.resolution, scene.origin, goal).dense()
    window = geodesic.distance_field(scene.navigable, scene.resolution, scene.origin, goal, reach)
    assert window.values.size < whole.size
    assert np.array_equal(window.dense(), np.where(whole <= reach, whole, np.inf))  # bit for bit, not within a bound
    assert np.isfinite(window.values).sum() > 10


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_an_anchored_field_is_the_whole_field_on_its_ellipse_and_inf_beyond(seed):
    scene = maze(rows=200, cols=260, seed=seed)
    rng = np.random.default_rng(seed)
    goal = scene.sample_navigable(rng)
    whole = geodesic.distance_field(scene.navigable, scene.resolution, scene.origin, goal).dense()
    anchor = next(a for a in (scene.sample_navigable(rng) for _ in range(1000)) if 2 < whole[scene.world_to_cell(a)] < 5)
    rows, cols = scene.shape
    xs = scene.origin[0] + (np.arange(cols) + 0.5) * scene.resolution
    ys = scene.origin[1] + (np.arange(rows) + 0.5) * scene.resolution
    to_anchor = np.hypot(xs[None, :] - anchor[0], ys[:, None] - anchor[1])
    reach = whole[scene.world_to_cell(anchor)] + 1.5
    anchored = geodesic.distance_field(scene.navigable, scene.resolution, scene.origin, goal, reach, anchor)
    assert anchored.values.size < whole.size
    assert np.array_equal(anchored.dense(), np.where(whole + to_anchor <= reach, whole, np.inf))  # bit for bit
    assert np.isfinite(anchored.values).sum() > 100
    assert anchored.sample(*anchor) == geodesic.GeodesicField.whole(whole, scene.resolution, scene.origin).sample(*anchor)


def test_the_scene_serves_a_wider_cached_field_and_widens_a_narrow_one():
    scene = maze()
    goal = scene.sample_navigable(np.random.default_rng(5))
    narrow = scene.geodesic_field(goal, 1.0)
    assert scene.geodesic_field(goal, 0.5) is narrow
    wide = scene.geodesic_field(goal, 3.0)
    assert np.isfinite(wide.values).sum() > np.isfinite(narrow.values).sum()
    assert np.array_equal(scene.geodesic_field(goal).dense(), scene.geodesic_field(goal, np.inf).dense())


def test_the_world_grows_its_goal_field_as_the_robot_walks_away_and_reads_whole_field_values():
    scene = maze()
    start, goal = (1.9, 3.5), (1.9, 3.0)  # in the corridor between the second and third wall
    assert scene.is_navigable(start) and scene.is_navigable(goal)
    world = World(scene, Episode("e", "maze", start, np.pi / 2, goal, 0.5), WorldConfig(max_steps=200))
    first_reach = world._field_reach
    whole = geodesic.distance_field(scene.navigable, scene.resolution, scene.origin, np.array(goal))
    for _ in range(16):  # 4 m away from the goal, up the corridor
        world.step(Action.FORWARD)
        expected = whole.sample(*world.robot_position)
        assert world.geodesic_to_goal() == expected
    assert world._field_reach > first_reach


def test_a_search_with_the_shared_scratch_equals_a_fresh_one_and_leaves_the_scratch_clean():
    scene = maze(seed=3)
    rng = np.random.default_rng(2)
    scratch = geodesic.AStarScratch(scene.shape)
    for _ in range(6):
        a, b = scene.sample_navigable(rng), scene.sample_navigable(rng)
        fresh = geodesic.grid_path(scene.navigable, scene.resolution, scene.origin, a, b)
        shared = geodesic.grid_path(scene.navigable, scene.resolution, scene.origin, a, b, scratch)
        assert np.array_equal(fresh, shared)
    assert np.isinf(scratch.cost).all() and (scratch.parent == -1).all() and not scratch.closed.any()


@pytest.mark.parametrize("density", [0.0, 0.02, 0.3, 0.9, 1.0])
def test_the_linear_time_transform_is_scipys_bit_for_bit(density):
    mask = np.random.default_rng(4).random((37, 53)) >= density
    assert np.array_equal(np.sqrt(squared_distance_to_false(mask)), ndimage.distance_transform_edt(mask))


def cached_config(tmp_path) -> GridCacheConfig:
    return GridCacheConfig(directory=str(tmp_path), min_cells=0)


def test_the_grid_cache_round_trips_and_matches_computed_grids(tmp_path):
    config = cached_config(tmp_path)
    assert not attach_cached_grids(maze(), config)  # first load: computed and written
    loaded = maze()
    assert attach_cached_grids(loaded, config)
    computed = maze()
    for name in Scene.DERIVED_GRIDS:
        assert np.array_equal(getattr(loaded, name), getattr(computed, name))


@pytest.mark.parametrize("damage", ["truncate", "flip", "foreign", "garbage"])
def test_a_damaged_or_foreign_cache_file_is_rebuilt_never_used(tmp_path, damage):
    config = cached_config(tmp_path)
    attach_cached_grids(maze(), config)
    path = cache_path(maze(), config)
    data = path.read_bytes()
    if damage == "truncate":
        path.write_bytes(data[: len(data) // 2])
    elif damage == "flip":
        path.write_bytes(data[:-10] + bytes([data[-10] ^ 1]) + data[-9:])
    elif damage == "foreign":  # another map's file under this map's name
        attach_cached_grids(maze(seed=7), config)
        path.write_bytes(cache_path(maze(seed=7), config).read_bytes())
    else:
        path.write_bytes(b"not a grid cache")
    assert not attach_cached_grids(maze(), config)  # rebuilt...
    assert attach_cached_grids(maze(), config)  # ...and rewritten whole
    assert np.array_equal(maze().navigable, _loaded(config).navigable)


def _loaded(config) -> Scene:
    scene = maze()
    attach_cached_grids(scene, config)
    return scene


def test_the_cache_folder_is_trimmed_to_its_size_limit(tmp_path):
    one = GridCacheConfig(directory=str(tmp_path), min_cells=0, max_bytes=1)
    for seed in range(3):
        attach_cached_grids(maze(seed=seed), one)
    assert [p.name for p in tmp_path.glob("*.grids")] == [cache_path(maze(seed=2), one).name]


def test_more_humans_than_the_floor_holds_is_refused_with_the_maximum():
    from huma.errors import HumaError
    from huma.sim.generate import GeneratorConfig, human_capacity, with_human_count

    scene = maze()
    ep = Episode("e", "maze", (1.9, 3.5), 0.0, (1.9, 3.0), 0.5)
    most = human_capacity(scene, GeneratorConfig())
    with pytest.raises(HumaError, match=f"at most {most} people"):
        with_human_count(ep, most + 1, scene)


def test_a_map_too_large_for_memory_is_refused_with_its_size_before_loading():
    from huma.errors import InputError
    from huma.sim.mapio import check_memory

    with pytest.raises(InputError, match="40000 x 30000 cells.*GB"):
        check_memory(40000, 30000, "big.pgm", available=2**30)
    check_memory(2000, 2000, "ok.pgm", available=2**30)
