import numpy as np

from huma.sim.render import CEILING, FLOOR, FURNITURE, FURNITURE_TOP, HUMAN, WALL, DepthCamera, render, render_depth_batch
from tests.conftest import box_room

CAM = DepthCamera(width=64, height=64)


def test_wall_depth_is_analytic_z_depth(room):
    # facing +x from x=1: the far wall's face is at x = 7.9 (z-depth 6.9) for the central columns,
    # the side walls at y = 0.1 and 5.9 (2.9 m to each side) for the outer ones
    depth, label, _ = render(room, CAM, 1.0, 3.0, 0.0, np.zeros((0, 2)))
    mid = CAM.height // 2
    lateral = np.abs(CAM.column_slopes) * 6.9
    far = lateral < 2.85
    side = np.abs(CAM.column_slopes) > 2.9 / 6.9 + 0.02
    assert np.allclose(depth[mid, far], 6.9, atol=1e-4)
    assert np.allclose(depth[mid, side], 2.9 / np.abs(CAM.column_slopes[side]), atol=1e-4)
    assert (label[mid - 1 : mid + 1, :] == WALL).all()


def test_floor_and_ceiling_rows_match_pinhole_geometry(room):
    depth, label, _ = render(room, CAM, 1.0, 3.0, 0.0, np.zeros((0, 2)))
    slope = CAM.row_slopes[-1]  # bottom row looks down
    assert label[-1, 32] == FLOOR
    assert np.isclose(depth[-1, 32], 1.25 / -slope, atol=1e-4)
    assert label[0, 32] == CEILING
    assert np.isclose(depth[0, 32], (2.6 - 1.25) / CAM.row_slopes[0], atol=1e-4)


def test_box_side_and_top_faces():
    scene = box_room(width_m=10.0)
    # a table 0.75 m high covering x in [4, 5), y in [2, 4)
    scene.height[40:80, 80:100] = 0.75
    depth, label, _ = render(scene, CAM, 1.0, 3.0, 0.0, np.zeros((0, 2)))
    col = 32  # near the optical axis: the ray hits the box side at x = 4, z-depth 3
    rows_side = np.nonzero(label[:, col] == FURNITURE)[0]
    assert len(rows_side) > 0
    assert np.allclose(depth[rows_side, col], 3.0, atol=1e-4)
    # pixels above the side band looking down see the top face: z-depth = (1.25 - 0.75) / -slope
    top_rows = np.nonzero(label[:, col] == FURNITURE_TOP)[0]
    assert len(top_rows) > 0
    expected = (0.75 - 1.25) / CAM.row_slopes[top_rows]
    assert np.allclose(depth[top_rows, col], expected, atol=1e-4)
    assert ((expected >= 3.0 - 1e-6) & (expected <= 4.0 + 1e-6)).all()


def test_human_cylinder_depth(room):
    # a person 3 m ahead: the central ray meets the cylinder at x = 4 - 0.3
    depth, label, _ = render(room, CAM, 1.0, 3.0, 0.0, np.array([[4.0, 3.0]]))
    mid = CAM.height // 2
    col = CAM.width // 2
    assert label[mid, col] == HUMAN
    x_c = CAM.column_slopes[col]
    # exact ray-circle entry for the column's direction (1, -x_c)
    d = np.array([1.0, -x_c])
    p = np.array([1.0 - 4.0, 0.0])
    a, b, c = d @ d, 2 * p @ d, p @ p - 0.3**2
    t0 = (-b - np.sqrt(b * b - 4 * a * c)) / (2 * a)
    assert np.isclose(depth[mid, col], t0, atol=1e-4)
    # the person is 1.7 m tall: rows looking above 1.7 m at that distance miss it
    above = 1.25 + t0 * CAM.row_slopes > 1.7 + 1e-3
    assert not (label[above, col] == HUMAN).any()


def test_depth_is_clipped_to_max_range():
    scene = box_room(width_m=30.0)
    depth, _, _ = render(scene, DepthCamera(width=16, height=16), 1.0, 3.0, 0.0, np.zeros((0, 2)))
    assert depth.max() <= 10.0 + 1e-6
    assert np.isclose(depth[8, 8], 10.0)


def test_batch_matches_single(room):
    poses = np.array([[1.0, 3.0, 0.0], [2.0, 2.0, 1.0], [4.0, 4.0, -2.0]])
    humans = np.zeros((3, 6, 2))
    humans[:, 0] = [5.0, 3.0]
    counts = np.array([1, 0, 1])
    batch = render_depth_batch(room, CAM, poses, humans, counts)
    for k in range(3):
        single, _, _ = render(room, CAM, *poses[k], humans[k, : counts[k]])
        assert np.array_equal(batch[k], single)


def test_free_skip_is_distance_to_another_height():
    scene = box_room(width_m=2.0, depth_m=2.0)  # 40x40 cells, walls 2 cells thick
    scene.height[10:20, 10:30] = 0.75  # a 10x20-cell table
    skip = scene.free_skip
    assert skip[0, 0] == 1  # the map border counts as another height
    assert skip[15, 20] == 5  # table centre: its edge rows 10 and 19 are 5 cells away...
    assert skip[10, 20] == 1 and skip[9, 20] == 1  # ...and both sides of the edge are 1 away
    assert skip[30, 20] == 8  # free cell: the nearest obstacle is the wall in rows 38-39


def test_jumping_uniform_squares_matches_the_cell_by_cell_walk():
    # furniture blocks, a shelf, people: jumping across uniform squares must not change a pixel
    scene = box_room(width_m=10.0)
    scene.height[40:80, 80:100] = 0.75
    scene.height[20:30, 120:180] = 0.45
    scene.height[90:100, 140:150] = 1.9
    humans = np.array([[3.0, 3.4], [6.0, 2.0]])
    walked = box_room(width_m=10.0)
    walked.height[:] = scene.height
    walked.__dict__["free_skip"] = np.ones_like(scene.free_skip)  # skip 1: never jump
    rng = np.random.default_rng(0)
    for _ in range(20):
        x, y, yaw = rng.uniform(0.5, 9.5), rng.uniform(0.5, 5.5), rng.uniform(-np.pi, np.pi)
        fast, slow = render(scene, CAM, x, y, yaw, humans), render(walked, CAM, x, y, yaw, humans)
        for a, b in zip(fast, slow):
            assert np.array_equal(a, b)
