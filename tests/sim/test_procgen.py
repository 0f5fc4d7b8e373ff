"""Procedural layouts: size, determinism, passability, furniture heights, exact rasterisation."""

import numpy as np
import pytest
from scipy import ndimage

from huma.errors import InputError
from huma.sim.procgen import (
    FURNITURE_HEIGHTS,
    KINDS,
    Box,
    Layout,
    generate_layout,
    kind_for_seed,
    office_kind_for_seed,
)

SEEDS = range(100)
RES = 0.05


@pytest.fixture(scope="module")
def layouts() -> dict[str, list[Layout]]:
    return {kind: [generate_layout(seed, kind) for seed in SEEDS] for kind in KINDS}


@pytest.fixture(scope="module")
def grids(layouts) -> dict[str, list[np.ndarray]]:
    return {kind: [layout.rasterize()[0] for layout in group] for kind, group in layouts.items()}


@pytest.fixture(scope="module")
def clearances(grids) -> dict[str, list[np.ndarray]]:
    """Per floor cell, the distance from its centre to the nearest obstacle cell's edge (m)."""
    return {kind: [(ndimage.distance_transform_edt(g == 0) - 0.5) * RES for g in group] for kind, group in grids.items()}


def all_layouts(layouts):
    return [(layout, k) for group in layouts.values() for k, layout in enumerate(group)]


def cells(rect) -> tuple[slice, slice]:
    x0, y0, x1, y1 = (round(v / RES) for v in rect)
    return slice(y0, y1), slice(x0, x1)


def test_area_in_range_and_rooms_tile_the_footprint(layouts, grids):
    for kind, group in layouts.items():
        areas = [layout.area for layout in group]
        assert 40 <= min(areas) and max(areas) <= 300, kind
        assert max(areas) - min(areas) > 60, f"{kind}: sizes should vary"
        for layout, grid in zip(group, grids[kind]):
            cover = np.zeros(grid.shape, int)
            for _, *rect in layout.rooms:
                cover[cells(rect)] += 1
            assert cover.max() == 1, f"{kind} {layout.seed}: rooms overlap"
            assert abs(cover.sum() * RES**2 - layout.area) < 1e-6
            assert np.all(grid[cover == 0] == layout.wall_height), "outside the building must be wall"


def test_same_seed_same_layout_and_seeds_differ(layouts):
    for kind, group in layouts.items():
        for seed in range(5):
            again = generate_layout(seed, kind)
            assert again == group[seed]
            assert np.array_equal(again.rasterize()[0], group[seed].rasterize()[0])
        assert len({layout.boxes for layout in group}) == len(group), f"{kind}: two seeds gave one layout"


def test_inflated_free_space_is_one_component_reaching_every_room(layouts, clearances):
    for kind, group in layouts.items():
        for layout, clearance in zip(group, clearances[kind]):
            human = clearance >= 0.3
            labels, n = ndimage.label(human)
            assert n == 1, f"{kind} {layout.seed}: free space for a 0.3 m human is split in {n}"
            robot_labels, _ = ndimage.label(clearance >= 0.25)
            main = np.argmax(np.bincount(robot_labels.ravel())[1:]) + 1
            for name, *rect in layout.rooms:
                assert human[cells(rect)].any(), f"{kind} {layout.seed}: {name} sealed off for humans"
                assert (robot_labels[cells(rect)] == main).any(), f"{kind} {layout.seed}: {name} unreachable"


def test_doors_are_passable_gaps(layouts, grids, clearances):
    for kind, group in layouts.items():
        for layout, grid, clearance in zip(group, grids[kind], clearances[kind]):
            assert len(layout.doors) >= len(layout.rooms) - 1, "every room needs a way in"
            human = clearance >= 0.3
            for door in layout.doors:
                x0, y0, x1, y1 = door
                assert max(x1 - x0, y1 - y0) >= 0.9 - 1e-9, f"{kind} {layout.seed}: door {door} too narrow"
                assert np.all(grid[cells(door)] == 0), f"{kind} {layout.seed}: door {door} is blocked"
                assert human[cells(door)].any(), f"{kind} {layout.seed}: a 0.3 m human cannot pass {door}"


def test_furniture_heights_are_realistic(layouts):
    expected = {"table": (0.72, 0.78), "counter": (0.88, 0.92), "bed": (0.45, 0.55), "sofa": (0.75, 0.85),
                "desk": (0.75, 0.75), "shelf": (1.8, 2.0), "wardrobe": (1.9, 2.0)}
    seen = set()
    for layout, _ in all_layouts(layouts):
        for box in layout.boxes:
            if box.label == "wall":
                continue
            seen.add(box.label)
            lo, hi = expected.get(box.label, FURNITURE_HEIGHTS[box.label])
            assert lo - 1e-9 <= box.height <= hi + 1e-9, box
            assert box.height <= 2.0 < layout.wall_height
    assert set(expected) <= seen, f"missing furniture: {set(expected) - seen}"


def test_walls_are_full_height_and_thin(layouts, grids):
    for kind, group in layouts.items():
        for layout, grid in zip(group, grids[kind]):
            assert layout.wall_height == 2.6
            walls = [b for b in layout.boxes if b.label == "wall"]
            assert all(b.height == 2.6 for b in walls)
            thickness = {round(min(b.xmax - b.xmin, b.ymax - b.ymin), 2) for b in walls}
            assert thickness <= {0.1, 0.15}, f"{kind} {layout.seed}: wall thicknesses {thickness}"
            border = np.concatenate([grid[0], grid[-1], grid[:, 0], grid[:, -1]])
            assert np.all(border == 2.6), "the building must be closed"


def test_rasterize_is_exact_for_snapped_boxes(layouts):
    for layout in (layouts["home"][3], layouts["office"][4], layouts["open_office"][5]):
        values = [v for b in layout.boxes for v in (b.xmin, b.ymin, b.xmax, b.ymax)]
        values += [v for r in layout.rooms for v in r[1:]] + [v for d in layout.doors for v in d]
        assert np.allclose(np.round(np.array(values) / RES) * RES, values, atol=1e-9), "not on the 5 cm grid"
        grid, origin = layout.rasterize()
        assert origin == (0.0, 0.0) and grid.dtype == np.float32
        assert grid.shape == (round(layout.depth / RES), round(layout.width / RES))
        # independent answer: a cell holds the highest box that contains its centre
        xc = (np.arange(grid.shape[1]) + 0.5) * RES
        yc = (np.arange(grid.shape[0]) + 0.5) * RES
        expected = np.full(grid.shape, layout.wall_height, np.float32)
        for _, x0, y0, x1, y1 in layout.rooms:
            expected[np.ix_((yc > y0) & (yc < y1), (xc > x0) & (xc < x1))] = 0
        for b in layout.boxes:
            inside = np.ix_((yc > b.ymin) & (yc < b.ymax), (xc > b.xmin) & (xc < b.xmax))
            expected[inside] = np.maximum(expected[inside], b.height)
        assert np.array_equal(grid, expected)


def test_rasterize_conventions_on_a_hand_built_layout():
    layout = Layout(
        kind="home", seed=0, width=3.0, depth=1.0, wall_height=2.6,
        rooms=(("room", 0.0, 0.0, 2.0, 1.0),),
        boxes=(Box(0.5, 0.2, 1.0, 0.4, 0.75, "table"), Box(0.9, 0.3, 1.1, 0.35, 0.9, "counter")),
    )
    grid, origin = layout.rasterize()
    assert origin == (0.0, 0.0) and grid.shape == (20, 60)
    assert np.all(grid[4:8, 10:18] == np.float32(0.75)), "row 0 is the lowest y"
    assert np.all(grid[6, 18:22] == np.float32(0.9)) and grid[4, 19] == np.float32(0.75), "max-combined"
    assert grid[10, 10] == 0 and np.all(grid[:, 40:] == np.float32(2.6)), "outside the rooms is wall"
    coarse, _ = Layout("home", 0, 1.0, 1.0, (Box(0.42, 0.0, 0.48, 1.0, 2.6, "wall"),), (("r", 0, 0, 1, 1),), 2.6).rasterize(0.2)
    assert coarse.shape == (5, 5) and np.all(coarse[:, 2] == np.float32(2.6)), "thin walls never vanish"


def test_kinds_and_the_seed_rule():
    assert [kind_for_seed(s) for s in range(7)] == ["home", "office", "home", "open_office", "home", "office", "home"]
    for seed in range(12):
        mixed = generate_layout(seed, "mixed")
        assert mixed.kind == kind_for_seed(seed)
        assert generate_layout(mixed.seed, mixed.kind) == mixed, "Layout.kind must rebuild the layout"
        assert generate_layout(seed, "office").kind == office_kind_for_seed(seed)


def test_room_programmes(layouts):
    for layout in layouts["home"]:
        names = [r[0] for r in layout.rooms]
        assert {"living", "bedroom", "bathroom"} <= set(names), (layout.seed, names)
    for layout in layouts["office"]:
        assert "corridor" in [r[0] for r in layout.rooms] or layout.kind == "open_office"
    for layout in layouts["open_office"]:
        labels = {b.label for b in layout.boxes}
        assert "open_plan" in [r[0] for r in layout.rooms] and {"desk", "partition"} <= labels
    bedrooms = [(layout, r) for layout in layouts["home"] for r in layout.rooms if r[0] == "bedroom"]
    with_bed = sum(
        any(b.label == "bed" and r[1] <= b.xmin and b.xmax <= r[3] and r[2] <= b.ymin and b.ymax <= r[4] for b in layout.boxes)
        for layout, r in bedrooms
    )
    assert with_bed == len(bedrooms), "a room too small for a bed must not be called a bedroom"


@pytest.mark.parametrize(
    "call, message",
    [
        (lambda: generate_layout(0, "castle"), "field 'kind' must be one of home, office, open_office, mixed, got 'castle'"),
        (lambda: generate_layout(-1), "field 'seed' must be an integer >= 0, got -1"),
        (lambda: generate_layout(1.5), "field 'seed' must be an integer >= 0"),
        (lambda: Box(1.0, 0.0, 1.0, 1.0, 0.5, "table"), "Box 'table': field 'extent'"),
        (lambda: generate_layout(0).rasterize(0.0), "field 'resolution' must be > 0 metres"),
    ],
)
def test_bad_input_gives_one_clear_line(call, message):
    with pytest.raises(InputError, match=message) as error:
        call()
    assert "\n" not in str(error.value)


def test_layouts_command_draws_a_gallery_and_rejects_a_bad_kind(tmp_path, capsys):
    import argparse

    from huma.cli.layouts import register

    parser = argparse.ArgumentParser(prog="huma")
    register(parser.add_subparsers())
    args = parser.parse_args(["layouts", "--seeds", "0", "3", "--out", str(tmp_path / "g.png")])
    assert args.func(args) == 0
    assert (tmp_path / "g.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert "open_office" in capsys.readouterr().out
    args = parser.parse_args(["layouts", "--kind", "castle"])
    assert args.func(args) == 2
    captured = capsys.readouterr()
    assert captured.out == "" and captured.err.count("\n") == 1 and "kind" in captured.err
