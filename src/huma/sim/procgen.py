"""Seeded procedural indoor layouts: homes, cellular offices and open-plan offices.

There are no indoor floor plans that install with pip (``docs/procgen.md``), so huma grows its own.
A layout is a set of axis-aligned boxes (full-height walls and furniture of realistic heights) over
rectangular rooms that tile the building footprint. Every coordinate sits on the 5 cm grid, so
:meth:`Layout.rasterize` at 0.05 m is exact and the depth renderer can be checked against analytic
ray-box answers.

How a layout is made (all in integer 5 cm cells, all draws from one seeded generator):

1. **Zoning by guillotine cuts (a BSP tree).** Straight full-length cuts split the footprint into
   zones (a home's public zone and its private zone with a corridor, an office's corridor and room
   strips, an open-plan floor and its service strip), and each strip into rooms. Room types follow
   from sizes (the smallest room becomes the bathroom, the largest office room the meeting room).
2. **Doors.** Every planned link between two rooms becomes a gap of 0.9-1.0 m in their shared wall
   (1.2-2.0 m living/kitchen openings, no wall at all between a corridor and the room it opens
   into), at least 0.25 m from the wall's ends so perpendicular walls never narrow it.
3. **Furniture.** Each room type has a programme of furniture groups (a sofa with its coffee table,
   a bed with nightstands, a kitchen run with a fridge). A group is placed backed against a wall, in
   a corner, or free-standing. Two rules keep rooms open: groups stay clear of a 0.8 m zone on both
   sides of every door, and a group keeps at least ``furniture_gap`` (0.65 m, a human's diameter of
   0.6 m plus a cell) from other groups and from every wall it is not backed against.
4. **Check and repair.** The free space inflated by the human radius (0.3 m) is labelled with
   :func:`scipy.ndimage.label`; while it is split, a room has no reachable floor, or a door is not
   passable, the most recently placed group next to the problem loses its optional parts
   (nightstands, chairs, a fridge) and then goes entirely.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy import ndimage

from huma.errors import InputError

CELL = 0.05
"""Metres per grid cell: every layout coordinate is a multiple of this."""

KINDS = ("home", "office", "open_office")
"""Layout kinds a seed is generated as. ``"office"`` and ``"mixed"`` resolve to one of these."""

FURNITURE_HEIGHTS: dict[str, tuple[float, float]] = {
    "table": (0.72, 0.78),
    "coffee_table": (0.40, 0.50),
    "chair": (0.45, 0.50),
    "desk": (0.75, 0.75),
    "counter": (0.88, 0.92),
    "fridge": (1.70, 2.00),
    "bed": (0.45, 0.55),
    "nightstand": (0.50, 0.60),
    "sofa": (0.75, 0.85),
    "armchair": (0.75, 0.85),
    "tv_stand": (0.45, 0.60),
    "shelf": (1.80, 2.00),
    "wardrobe": (1.90, 2.00),
    "cabinet": (0.80, 1.20),
    "bathtub": (0.50, 0.60),
    "toilet": (0.40, 0.45),
    "vanity": (0.80, 0.90),
    "partition": (1.10, 1.30),
    "plant": (0.80, 1.50),
}
"""Height range in metres of every furniture label (walls are ``wall_height``)."""


@dataclass(frozen=True)
class ProcgenConfig:
    """Sizes of the generated buildings; lengths in metres, all snapped to :data:`CELL`."""

    wall_height: float = 2.6
    interior_wall: float = 0.10
    exterior_wall: float = 0.15
    door_width: tuple[float, float] = (0.9, 1.0)
    door_clear_depth: float = 0.8  # furniture-free depth on both sides of a door
    furniture_gap: float = 0.65  # furniture keeps this from other furniture and from walls it is not against
    clearance_radius: float = 0.3  # human radius: the inflated free space must stay connected
    home_area: tuple[float, float] = (45.0, 190.0)  # footprint before an optional corner cut
    office_area: tuple[float, float] = (80.0, 300.0)
    open_office_area: tuple[float, float] = (100.0, 300.0)


@dataclass(frozen=True)
class Box:
    """An axis-aligned obstacle from the floor up to ``height`` metres (``label``: 'wall', 'bed', ...)."""

    xmin: float
    ymin: float
    xmax: float
    ymax: float
    height: float
    label: str

    def __post_init__(self) -> None:
        if not (self.xmin < self.xmax and self.ymin < self.ymax and self.height > 0):
            extent = (self.xmin, self.ymin, self.xmax, self.ymax, self.height)
            raise InputError(f"Box '{self.label}'", "extent", "xmin < xmax, ymin < ymax and height > 0", extent)


@dataclass(frozen=True)
class Layout:
    """A building: boxes over rectangular rooms that tile its footprint.

    ``rooms`` are ``(name, xmin, ymin, xmax, ymax)`` rectangles between wall centre lines (the outer
    walls lie inside them); their union is the building and names repeat ('bedroom' twice).
    ``doors`` are the clear gaps cut through walls, ``(xmin, ymin, xmax, ymax)``.
    """

    kind: str
    seed: int
    width: float
    depth: float
    boxes: tuple[Box, ...]
    rooms: tuple[tuple[str, float, float, float, float], ...]
    wall_height: float
    doors: tuple[tuple[float, float, float, float], ...] = ()

    @property
    def area(self) -> float:
        """Footprint area in m² (the rooms tile it)."""
        return float(sum((r[3] - r[1]) * (r[4] - r[2]) for r in self.rooms))

    def rasterize(self, resolution: float = 0.05) -> tuple[np.ndarray, tuple[float, float]]:
        """Height grid float32[rows, cols] (row 0 = lowest y; cell (i, j) spans x in
        [ox + j*res, ox + (j+1)*res)) and origin (ox, oy).

        Cells outside the building hold ``wall_height``; boxes are max-combined. A cell takes a box
        when it overlaps the box, so thin walls never vanish at coarse resolutions; at 0.05 m (or a
        divisor of it) the grid is exact.
        """
        if not resolution > 0:
            raise InputError("Layout.rasterize", "resolution", "> 0 metres", resolution)
        rows = _cells_up(self.depth / resolution)
        cols = _cells_up(self.width / resolution)
        grid = np.full((rows, cols), self.wall_height, dtype=np.float32)
        for _, xmin, ymin, xmax, ymax in self.rooms:
            grid[_span(ymin, ymax, resolution), _span(xmin, xmax, resolution)] = 0.0
        for b in self.boxes:
            window = grid[_span(b.ymin, b.ymax, resolution), _span(b.xmin, b.xmax, resolution)]
            np.maximum(window, np.float32(b.height), out=window)
        return grid, (0.0, 0.0)


_EPS = 1e-6  # absorbs float error of metre coordinates that are multiples of the cell size


def _cells_up(x: float) -> int:
    return max(1, math.ceil(x - _EPS))


def _span(lo: float, hi: float, res: float) -> slice:
    """Cells [floor(lo/res), ceil(hi/res)) that overlap the interval [lo, hi)."""
    return slice(max(0, math.floor(lo / res + _EPS)), max(0, math.ceil(hi / res - _EPS)))


def inflated_free_space(height: np.ndarray, resolution: float, radius: float) -> np.ndarray:
    """Floor cells whose clearance is at least ``radius``, so a disc of that radius centred there
    touches no obstacle (to within half a cell). Clearance is the distance from the cell centre to
    the nearest obstacle cell's edge, ``(EDT - 0.5) * resolution``."""
    distance = ndimage.distance_transform_edt(height <= 0.0)
    return distance * resolution >= radius + 0.5 * resolution


# ---------------------------------------------------------------------------------------------
# Kinds and seeds

_KIND_STREAM = {"home": 1, "office": 2, "open_office": 3}


def kind_for_seed(seed: int) -> str:
    """The rule for mixed sets: even seeds are homes, odd seeds offices."""
    return "home" if seed % 2 == 0 else office_kind_for_seed(seed)


def office_kind_for_seed(seed: int) -> str:
    """An office seed divisible by 3 is an open-plan office, the others cellular offices."""
    return "open_office" if seed % 3 == 0 else "office"


def resolve_kind(seed: int, kind: str) -> str:
    """The concrete kind (one of :data:`KINDS`) that ``generate_layout(seed, kind)`` builds."""
    if kind == "mixed":
        return kind_for_seed(seed)
    if kind == "office":
        return office_kind_for_seed(seed)
    if kind in KINDS:
        return kind
    raise InputError("generate_layout", "kind", "one of home, office, open_office, mixed", kind)


# ---------------------------------------------------------------------------------------------
# Plans: rooms as integer cell rectangles and the links that become doors

Rect = tuple[int, int, int, int]  # x0, y0, x1, y1 in cells, half-open


@dataclass
class _Room:
    name: str
    rect: Rect


@dataclass
class _Plan:
    width: int
    depth: int
    rooms: list[_Room]
    links: list[tuple[int, int, str]]  # room a, room b, style: 'door' | 'wide' | 'open'


def _c(metres: float) -> int:
    return int(round(metres / CELL))


def _uc(rng: np.random.Generator, lo: float, hi: float) -> int:
    """A uniform length in [lo, hi] metres, in cells."""
    return _c(rng.uniform(lo, hi))


def _split(rng: np.random.Generator, a: int, b: int, target: float, min_width: float) -> list[int]:
    """Cut [a, b) into pieces about ``target`` m wide (each ±25 %) and at least ``min_width`` m: the
    last level of the BSP, a strip into rooms. Returns the cut positions including both ends."""
    length, lo = b - a, _c(min_width)
    n = max(1, round(length / _c(target)))
    while n > 1 and length // n < lo:
        n -= 1
    weights = rng.uniform(0.75, 1.25, size=n)
    cuts = [a] + [a + int(round(length * s)) for s in np.cumsum(weights)[:-1] / weights.sum()] + [b]
    if min(np.diff(cuts)) < lo:
        cuts = [a + (length * k) // n for k in range(n + 1)]
    return cuts


def _strip_rooms(rng, x0: int, x1: int, y0: int, y1: int, target: float, min_width: float) -> list[Rect]:
    cuts = _split(rng, x0, x1, target, min_width)
    return [(cuts[k], y0, cuts[k + 1], y1) for k in range(len(cuts) - 1)]


def _area(rect: Rect) -> int:
    return (rect[2] - rect[0]) * (rect[3] - rect[1])


def _footprint(rng, area_range: tuple[float, float], aspect: tuple[float, float]) -> tuple[int, int]:
    area, ratio = rng.uniform(*area_range), rng.uniform(*aspect)
    width = math.sqrt(area * ratio)
    return _c(width), _c(area / width)


def _plan_home(rng: np.random.Generator, cfg: ProcgenConfig) -> _Plan:
    """Public zone (living, kitchen) at one end; private zone with a corridor and bedrooms."""
    W, D = _footprint(rng, cfg.home_area, (1.0, 1.6))
    wp = int(np.clip(rng.uniform(0.35, 0.5) * W, _c(3.4), W - _c(3.8)))
    if W * D < _c(7.5) ** 2:  # studio: living with a kitchenette, bedroom and bathroom off it
        bath = _uc(rng, 1.8, 2.3)
        rooms = [_Room("living", (0, 0, wp, D)), _Room("bedroom", (wp, bath, W, D)), _Room("bathroom", (wp, 0, W, bath))]
        return _Plan(W, D, rooms, [(0, 1, "door"), (0, 2, "door")])

    cw = _uc(rng, 1.2, 1.5)
    if D - cw >= 2 * _c(2.7):  # double-loaded corridor
        south = int(np.clip(rng.uniform(0.4, 0.6) * (D - cw), _c(2.7), D - cw - _c(2.7)))
        yc, strips = south, [(0, south), (south + cw, D)]
    elif rng.random() < 0.5:
        yc, strips = 0, [(cw, D)]
    else:
        yc, strips = D - cw, [(0, D - cw)]

    rooms = [_Room("living", (0, 0, wp, D))]
    links: list[tuple[int, int, str]] = []
    kd, margin = _uc(rng, 2.6, 3.4), _c(0.3)
    kitchen_options = []
    if D - kd >= _c(3.4) and rng.random() < 0.75:
        if kd <= yc - margin:
            kitchen_options.append((0, kd))
        if D - kd >= yc + cw + margin:
            kitchen_options.append((D - kd, D))
    if kitchen_options:
        k0, k1 = kitchen_options[rng.integers(len(kitchen_options))]
        living = (0, kd, wp, D) if k0 == 0 else (0, 0, wp, k0)
        rooms = [_Room("living", living), _Room("kitchen", (0, k0, wp, k1))]
        links.append((0, 1, "wide" if rng.random() < 0.6 else "door"))
    corridor = len(rooms)
    rooms.append(_Room("corridor", (wp, yc, W, yc + cw)))
    links.append((0, corridor, "open"))

    private: list[int] = []
    for y0, y1 in strips:
        target = rng.uniform(3.0, 4.0)
        if len(strips) == 1:  # one strip must still hold a bedroom and a bathroom
            target = min(target, (W - wp) * CELL / 2)
        for rect in _strip_rooms(rng, wp, W, y0, y1, target, 1.8):
            private.append(len(rooms))
            rooms.append(_Room("bedroom", rect))
            links.append((corridor, private[-1], "door"))
    by_size = sorted(private, key=lambda i: _area(rooms[i].rect))
    n, big = len(by_size), W * D > _c(11) ** 2
    names = ["bathroom"] + (["bathroom" if big else "study"] if n >= 5 else []) + (["study"] if n >= 6 else [])
    for i, name in zip(by_size, names):
        narrow = rooms[i].rect[2] - rooms[i].rect[0] < _c(2.4)
        rooms[i].name = "storage" if name == "study" and narrow else name
    bathrooms = names.count("bathroom")

    for i in list(private):  # deep rooms give their back to an en-suite bathroom or a closet
        x0, y0, x1, y1 = rooms[i].rect
        name = rooms[i].name
        if y1 - y0 < _c(5.2) or (name != "bathroom" and (x1 - x0 < _c(2.8) or rng.random() < 0.5)):
            continue
        back = y1 - y0 - _uc(rng, 2.2, 3.0) if name == "bathroom" else _uc(rng, 1.8, 2.3)
        ensuite = name == "bedroom" and sum(r.name == "bathroom" for r in rooms) <= bathrooms and rng.random() < 0.6
        front, rear = ((x0, y0, x1, y1 - back), (x0, y1 - back, x1, y1)) if y0 >= yc else ((x0, y0 + back, x1, y1), (x0, y0, x1, y0 + back))
        rooms[i].rect = front
        rooms.append(_Room("bathroom" if ensuite else "storage", rear))
        links.append((i, len(rooms) - 1, "door"))

    if W * D > _c(8.5) ** 2 and rng.random() < 0.35:
        _cut_corner(rng, W, D, rooms, links, min_area=_c(6.4) ** 2)
    return _Plan(W, D, rooms, links)


def _cut_corner(rng, W: int, D: int, rooms: list[_Room], links: list[tuple[int, int, str]], min_area: int) -> None:
    """Make an L-shaped home by dropping a bedroom-like room that fills a corner of the bounding box
    and hangs off the corridor alone (so nothing else loses its way in)."""
    degree = {i: sum(i in link[:2] for link in links) for i in range(len(rooms))}
    corners = [
        i for i, r in enumerate(rooms)
        if r.name in ("bedroom", "study", "storage") and degree[i] == 1
        and (r.rect[0] == 0 or r.rect[2] == W) and (r.rect[1] == 0 or r.rect[3] == D)
    ]
    total = sum(_area(r.rect) for r in rooms)
    corners = [i for i in corners if total - _area(rooms[i].rect) >= min_area]
    if sum(r.name == "bedroom" for r in rooms) < 2 or not corners:
        return
    drop = corners[rng.integers(len(corners))]
    rooms.pop(drop)
    links[:] = [(a - (a > drop), b - (b > drop), s) for a, b, s in links if drop not in (a, b)]


def _plan_office(rng: np.random.Generator, cfg: ProcgenConfig) -> _Plan:
    """Cellular office: a corridor along the long axis (and a cross corridor in long buildings)
    with offices, meeting rooms, a kitchenette, restrooms and storage on both sides."""
    W, D = _footprint(rng, cfg.office_area, (1.2, 2.2))
    cw = _uc(rng, 1.5, 2.0)
    if D - cw >= 2 * _c(3.0):
        south = int(np.clip(rng.uniform(0.4, 0.6) * (D - cw), _c(3.0), D - cw - _c(3.0)))
        yc, strips = south, [(0, south), (south + cw, D)]
    else:
        yc, strips = (0, [(cw, D)]) if rng.random() < 0.5 else (D - cw, [(0, D - cw)])
    rooms = [_Room("corridor", (0, yc, W, yc + cw))]
    links: list[tuple[int, int, str]] = []
    spans = [(0, W)]
    if W >= _c(16.0):
        xc = int(rng.uniform(0.35, 0.65) * W)
        spans = [(0, xc), (xc + cw, W)]
        for y0, y1 in strips:
            rooms.append(_Room("corridor", (xc, y0, xc + cw, y1)))
            links.append((0, len(rooms) - 1, "open"))
    cells: list[int] = []
    for y0, y1 in strips:
        for x0, x1 in spans:
            for rect in _strip_rooms(rng, x0, x1, y0, y1, rng.uniform(3.0, 4.2), 2.0):
                cells.append(len(rooms))
                rooms.append(_Room("office", rect))
                links.append((0, cells[-1], "door"))
    _assign_office_rooms(rng, rooms, cells)
    return _Plan(W, D, rooms, links)


def _assign_office_rooms(rng, rooms: list[_Room], cells: list[int]) -> None:
    """Size decides: the largest rooms hold meetings, the smallest are restrooms and storage, one
    mid-sized room is the kitchenette; the rest are offices."""
    by_size = sorted(cells, key=lambda i: _area(rooms[i].rect))
    n = len(by_size)
    names = ["restroom"] + (["storage"] if n >= 5 else []) + (["restroom"] if n >= 10 else [])
    for i, name in zip(by_size, names):
        rooms[i].name = name
    for i in by_size[::-1][: 1 + (n >= 8)]:
        rooms[i].name = "meeting"
    offices = [i for i in by_size if rooms[i].name == "office"]
    if n >= 4 and offices:
        rooms[offices[rng.integers(len(offices))]].name = "kitchen"


def _plan_open_office(rng: np.random.Generator, cfg: ProcgenConfig) -> _Plan:
    """Open-plan office: one open floor of desk islands with a strip of enclosed service rooms along
    a long wall (a short one in shallow buildings), and a second strip along a short wall in long
    buildings."""
    W, D = _footprint(rng, cfg.open_office_area, (1.2, 2.0))
    s, target = _uc(rng, 3.0, 4.2), rng.uniform(3.0, 4.5)
    if D - s < _c(6.0):  # shallow: service rooms along the east wall, split along y
        rooms = [_Room("open_plan", (0, 0, W - s, D))]
        strip = [(W - s, r[0], W, r[2]) for r in _strip_rooms(rng, 0, D, 0, s, target, 2.2)]
    else:
        west = _uc(rng, 3.0, 4.0) if W >= _c(18.0) and rng.random() < 0.5 else 0
        rooms = [_Room("open_plan", (west, 0, W, D - s))]
        first = west + _uc(rng, 1.8, 3.0) if west else 0  # the corner room must reach the open floor
        cuts = ([0] if west else []) + _split(rng, first, W, target, 2.2)
        strip = [(cuts[k], D - s, cuts[k + 1], D) for k in range(len(cuts) - 1)]
        if west:
            strip += [(0, r[0], west, r[2]) for r in _strip_rooms(rng, 0, D - s, 0, west, target, 2.2)]
    service = list(range(1, len(strip) + 1))
    rooms += [_Room("office", rect) for rect in strip]
    _assign_office_rooms(rng, rooms, service)
    return _Plan(W, D, rooms, [(0, i, "door") for i in service])


_PLANNERS = {"home": _plan_home, "office": _plan_office, "open_office": _plan_open_office}


def _orient(rng: np.random.Generator, plan: _Plan) -> _Plan:
    """Random mirror in x and y and a random transpose, so zones are not always in the same place."""
    W, D = plan.width, plan.depth
    flip_x, flip_y, swap = rng.random(3) < 0.5
    for room in plan.rooms:
        x0, y0, x1, y1 = room.rect
        if flip_x:
            x0, x1 = W - x1, W - x0
        if flip_y:
            y0, y1 = D - y1, D - y0
        room.rect = (y0, x0, y1, x1) if swap else (x0, y0, x1, y1)
    if swap:
        plan.width, plan.depth = D, W
    return plan


# ---------------------------------------------------------------------------------------------
# Walls and doors


@dataclass
class _Structure:
    walls: list[Rect]
    doors: list[Rect]  # clear gaps through walls
    zones: list[Rect]  # furniture-free areas on both sides of each door
    interiors: list[Rect]  # per room: the floor inside its walls


def _shared(a: Rect, b: Rect) -> tuple[str, int, int, int] | None:
    """The border two rooms share: ('v', x, y0, y1) or ('h', y, x0, x1); None if they only touch at
    a corner or not at all (two rectangles share at most one border)."""
    if a[2] == b[0] or b[2] == a[0]:
        lo, hi = max(a[1], b[1]), min(a[3], b[3])
        if hi > lo:
            return "v", (a[2] if a[2] == b[0] else a[0]), lo, hi
    if a[3] == b[1] or b[3] == a[1]:
        lo, hi = max(a[0], b[0]), min(a[2], b[2])
        if hi > lo:
            return "h", (a[3] if a[3] == b[1] else a[1]), lo, hi
    return None


def _wall_rect(axis: str, k: int, lo: int, hi: int, below: int, above: int) -> Rect:
    """A wall along border line ``k`` covering [lo, hi) along it and [k - below, k + above) across."""
    return (k - below, lo, k + above, hi) if axis == "v" else (lo, k - below, hi, k + above)


def _build_structure(rng: np.random.Generator, plan: _Plan, cfg: ProcgenConfig) -> _Structure:
    t_in, t_out = _c(cfg.interior_wall), _c(cfg.exterior_wall)
    below, above = t_in // 2, t_in - t_in // 2
    clear = _c(cfg.door_clear_depth)
    margin = max(5, t_out + 2)  # doors keep 0.25 m from the ends of their wall, clear of the walls there
    links = {(min(a, b), max(a, b)): style for a, b, style in plan.links}
    rects = [room.rect for room in plan.rooms]
    walls: list[Rect] = []
    doors: list[Rect] = []
    zones: list[Rect] = []
    borders: list[list[tuple[int, int, int]]] = [[] for _ in rects]  # per room: (side, lo, hi)

    for i in range(len(rects)):
        for j in range(i + 1, len(rects)):
            seg = _shared(rects[i], rects[j])
            if seg is None:
                continue
            axis, k, lo, hi = seg
            for room in (i, j):
                side = (0 if rects[room][0] == k else 2) if axis == "v" else (1 if rects[room][1] == k else 3)
                borders[room].append((side, lo, hi))
            style = links.get((i, j))
            if style is None:
                walls.append(_wall_rect(axis, k, lo - below, hi + above, below, above))
                continue
            width = _uc(rng, 1.2, 2.0) if style == "wide" else _uc(rng, *cfg.door_width)
            width = max(_c(cfg.door_width[0]), min(width, hi - lo - 2 * margin))
            if style == "open" or hi - lo < width + 2 * margin:
                if hi - lo - 2 * t_out < _c(cfg.door_width[0]):
                    raise RuntimeError(f"procgen: border of {hi - lo} cells is too short for a door")
                doors.append(_wall_rect(axis, k, lo + t_out, hi - t_out, below, above))
                zones.append(_wall_rect(axis, k, lo, hi, below + clear, above + clear))
                continue
            slack, where = hi - lo - 2 * margin - width, rng.random()  # doors sit near a corner or anywhere
            d0 = lo + margin + (0 if where < 0.35 else slack if where < 0.7 else int(rng.integers(slack + 1)))
            walls.append(_wall_rect(axis, k, lo - below, d0, below, above))
            walls.append(_wall_rect(axis, k, d0 + width, hi + above, below, above))
            doors.append(_wall_rect(axis, k, d0, d0 + width, below, above))
            zones.append(_wall_rect(axis, k, d0 - 2, d0 + width + 2, below + clear, above + clear))

    interiors = []
    for r, rect in enumerate(rects):
        inset = [above, above, below, below]  # the part of an interior wall on this room's side
        for side in range(4):
            axis_lo, axis_hi = (rect[1], rect[3]) if side in (0, 2) else (rect[0], rect[2])
            covered = sorted((lo, hi) for s, lo, hi in borders[r] if s == side)
            cursor = axis_lo
            for lo, hi in covered + [(axis_hi, axis_hi)]:
                if lo > cursor:  # an exterior stretch of this side: the outer wall lies inside the room
                    k = rect[side]
                    inward = (0, t_out) if side in (0, 1) else (t_out, 0)
                    walls.append(_wall_rect("v" if side in (0, 2) else "h", k, cursor, lo, *inward))
                    inset[side] = t_out
                cursor = max(cursor, hi)
        interiors.append((rect[0] + inset[0], rect[1] + inset[1], rect[2] - inset[2], rect[3] - inset[3]))
    return _Structure(walls, doors, zones, interiors)


# ---------------------------------------------------------------------------------------------
# Furniture

Part = tuple[int, int, int, int, float, str]  # u0, v0, u1, v1 (cells, group frame), height, label


@dataclass
class _Group:
    """Furniture that is placed as a unit, in a frame with u along the backing wall and v away from
    it. ``where`` is 'wall' (backed against a wall), 'corner' (also against an end wall) or 'center'
    (free-standing). Parts after the first are optional: repair drops them first."""

    parts: list[Part]
    where: str


@dataclass
class _Placed:
    room: int
    parts: list[tuple[Rect, float, str]]

    @property
    def rect(self) -> Rect:
        xs0, ys0, xs1, ys1 = zip(*(p[0] for p in self.parts))
        return min(xs0), min(ys0), max(xs1), max(ys1)


def _part(rng, u0: float, v0: float, u1: float, v1: float, label: str) -> Part:
    lo, hi = FURNITURE_HEIGHTS[label]
    return _c(u0), _c(v0), _c(u1), _c(v1), round(float(rng.uniform(lo, hi)), 2), label


def _single(rng, label: str, length: tuple[float, float], depth: tuple[float, float], where: str = "wall") -> _Group:
    return _Group([_part(rng, 0, 0, rng.uniform(*length), rng.uniform(*depth), label)], where)


def _sofa_set(rng) -> _Group:
    length, depth, table = rng.uniform(1.8, 2.4), rng.uniform(0.85, 1.0), rng.uniform(1.0, 1.2)
    u0 = (length - table) / 2
    return _Group([_part(rng, 0, 0, length, depth, "sofa"),
                   _part(rng, u0, depth + 0.45, u0 + table, depth + 1.0, "coffee_table")], "wall")


def _bed(rng, area: float) -> _Group:
    """A double bed (a single one in small rooms) with its head at the wall and two nightstands."""
    width = rng.uniform(1.4, 1.8) if area >= 9.0 and rng.random() < 0.7 else rng.uniform(0.9, 1.0)
    length, stand = rng.uniform(2.0, 2.1), 0.45
    return _Group([_part(rng, stand, 0, stand + width, length, "bed"),
                   _part(rng, 0, 0, stand, 0.4, "nightstand"),
                   _part(rng, stand + width, 0, 2 * stand + width, 0.4, "nightstand")], "wall")


def _kitchen_run(rng) -> _Group:
    """Counters 0.6 m deep ending in a fridge, straight or turning along the end wall (an L); the
    corner placement puts the group's u = 0 end (the turn) against that wall."""
    length = rng.uniform(1.8, 3.0)
    parts = [_part(rng, 0, 0, length - 0.7, 0.6, "counter"), _part(rng, length - 0.7, 0, length, 0.7, "fridge")]
    if rng.random() < 0.5:
        parts.insert(1, _part(rng, 0, 0.6, 0.6, 0.6 + rng.uniform(1.0, 1.8), "counter"))
    return _Group(parts, "corner")


def _table_set(rng, length: tuple[float, float], width: tuple[float, float]) -> _Group:
    """A table with chairs tucked 0.1 m under both long sides."""
    tl, tw, chair = rng.uniform(*length), rng.uniform(*width), 0.45
    parts = [_part(rng, 0, chair - 0.1, tl, chair - 0.1 + tw, "table")]
    n = max(1, int(tl // 0.65))
    pitch = tl / n
    for k in range(n):
        u = k * pitch + (pitch - chair) / 2
        parts.append(_part(rng, u, 0, u + chair, chair, "chair"))
        parts.append(_part(rng, u, tw + chair - 0.2, u + chair, tw + 2 * chair - 0.2, "chair"))
    return _Group(parts, "center")


def _toilets(rng, n: int) -> _Group:
    return _Group([_part(rng, 0.8 * k, 0, 0.8 * k + 0.4, 0.7, "toilet") for k in range(n)], "wall")


def _programme(rng, name: str, size: tuple[float, float], kind: str, has_kitchen: bool) -> list[_Group]:
    """The furniture a room of this type (floor ``size`` in metres) gets, most important first (the
    first tries hardest)."""
    area, longest = size[0] * size[1], max(size) - 1.4  # a table leaves a passage at both ends

    def chance(p: float) -> int:
        return int(rng.random() < p)

    def shelves(n: int) -> list[_Group]:
        return [_single(rng, "shelf", (0.8, 1.6), (0.35, 0.4)) for _ in range(n)]

    def cabinets(n: int) -> list[_Group]:
        return [_single(rng, "cabinet", (0.8, 1.2), (0.4, 0.5)) for _ in range(n)]

    def plants(n: int) -> list[_Group]:
        return [_single(rng, "plant", (0.4, 0.5), (0.4, 0.5), "corner") for _ in range(n)]

    if name == "living":
        groups = [_kitchen_run(rng)] if not has_kitchen else []
        groups += [_sofa_set(rng), _single(rng, "tv_stand", (1.2, 1.8), (0.4, 0.5))]
        if area >= 16 or not has_kitchen:
            groups.append(_table_set(rng, (1.2, 1.8), (0.8, 1.0)))
        groups += shelves(chance(0.7)) + [_single(rng, "armchair", (0.8, 0.9), (0.8, 0.9))] * chance(0.5)
        return groups + [_sofa_set(rng)] * (area > 35 and chance(0.5)) + plants(int(area // 15))
    if name == "kitchen":
        return [_kitchen_run(rng)] + [_table_set(rng, (0.8, 1.2), (0.7, 0.8))] * (kind != "home" or chance(0.6))
    if name == "bedroom":
        groups = [_bed(rng, area), _single(rng, "wardrobe", (1.0, 2.0), (0.55, 0.6))]
        return groups + [_single(rng, "desk", (1.0, 1.4), (0.6, 0.7))] * chance(0.4) + shelves(chance(0.3))
    if name == "bathroom":
        tub = [_single(rng, "bathtub", (1.6, 1.7), (0.7, 0.8), "corner")] * chance(0.6)
        return tub + [_single(rng, "vanity", (0.6, 1.2), (0.45, 0.55)), _toilets(rng, 1)]
    if name == "study":
        return [_single(rng, "desk", (1.2, 1.6), (0.6, 0.8))] + shelves(2)
    if name == "storage":
        return shelves(3)
    if name == "corridor":
        return cabinets(chance(0.4)) + plants(chance(0.3))
    if name == "office":
        desks = [_single(rng, "desk", (1.4, 1.6), (0.7, 0.8)) for _ in range(1 + (area > 12) + (area > 18))]
        return desks + cabinets(1) + shelves(chance(0.5)) + plants(chance(0.3))
    if name == "meeting":
        table = _table_set(rng, (1.6, float(np.clip(longest, 1.6, 3.2))), (0.9, 1.2))
        return [table] + cabinets(chance(0.5)) + plants(chance(0.4))
    if name == "restroom":
        return [_single(rng, "vanity", (1.0, 1.6), (0.45, 0.55)), _toilets(rng, 1 + int(area > 6) + int(area > 10))]
    if name == "open_plan":  # the desk islands come first, from _desk_islands
        groups = cabinets(int(rng.integers(1, 4))) + shelves(int(rng.integers(0, 3))) + plants(int(rng.integers(1, 4)))
        return groups + [_sofa_set(rng)] * chance(0.4)
    raise ValueError(f"procgen: no furniture programme for room type {name!r}")


def _separation(a: Rect, b: Rect) -> int:
    """Chebyshev gap between two rectangles in cells (negative when they overlap)."""
    return max(a[0] - b[2], b[0] - a[2], a[1] - b[3], b[1] - a[3])


def _fits(rect: Rect, interior: Rect, touching: tuple[int, ...], zones: list[Rect], others: list[Rect], gap: int) -> bool:
    """Inside the room, at least ``gap`` from the walls it is not backed against (``touching``:
    0 W, 1 S, 2 E, 3 N) and from other furniture, and clear of door zones. A narrower slit beside a
    group is a dead end closed by its backing wall, so it cannot cut the free space in two."""
    wall_gaps = (rect[0] - interior[0], rect[1] - interior[1], interior[2] - rect[2], interior[3] - rect[3])
    for side, g in enumerate(wall_gaps):
        if g < 0 or (g < gap and side not in touching):
            return False
    return all(_separation(rect, z) >= 0 for z in zones) and all(_separation(rect, o) >= gap for o in others)


def _try_place(rng, group: _Group, interior: Rect, zones: list[Rect], others: list[Rect], gap: int, attempts: int = 8):
    """Random poses for the group until one fits; the parts in world cells, or None."""
    length = max(p[2] for p in group.parts)
    depth = max(p[3] for p in group.parts)
    ix0, iy0, ix1, iy1 = interior
    for _ in range(attempts):
        if group.where == "center":  # anywhere at least ``gap`` from the walls, turned or not
            swap = rng.random() < 0.5
            w, d = (depth, length) if swap else (length, depth)
            room_x, room_y = ix1 - ix0 - w - 2 * gap, iy1 - iy0 - d - 2 * gap
            if room_x < 0 or room_y < 0:
                continue
            ox = ix0 + gap + int(room_x * rng.uniform(0.2, 0.8))
            oy = iy0 + gap + int(room_y * rng.uniform(0.2, 0.8))
            flip, touching = False, ()
            place = _free_frame(ox, oy, swap)
        else:
            side = int(rng.integers(4))
            along = (iy1 - iy0) if side in (0, 2) else (ix1 - ix0)
            free = along - length
            if free < 0:
                continue
            if group.where == "corner" or rng.random() < 0.4:
                offset = 0 if rng.random() < 0.5 else free
            else:
                offset = int(rng.integers(0, free + 1))
            flip = group.where == "corner" and offset == free and free > 0
            touching = (side, (side + 1) % 4, (side + 3) % 4)
            place = _wall_frame(side, offset, interior)
        parts = []
        for u0, v0, u1, v1, height, label in group.parts:
            if flip:
                u0, u1 = length - u1, length - u0
            parts.append((place(u0, v0, u1, v1), height, label))
        rect = _Placed(-1, parts).rect
        if _fits(rect, interior, touching, zones, others, gap):
            return parts
    return None


def _free_frame(ox: int, oy: int, swap: bool):
    """Map a free-standing group's frame to world cells with its origin at (ox, oy), u along x (or
    along y when ``swap``)."""
    if swap:
        return lambda u0, v0, u1, v1: (ox + v0, oy + u0, ox + v1, oy + u1)
    return lambda u0, v0, u1, v1: (ox + u0, oy + v0, ox + u1, oy + v1)


def _wall_frame(side: int, offset: int, interior: Rect):
    """Map a group's (u along the wall, v away from it) frame to world cells for a backing wall on
    ``side`` (0 W, 1 S, 2 E, 3 N) with the group starting ``offset`` cells along it."""
    ix0, iy0, ix1, iy1 = interior
    if side == 0:
        return lambda u0, v0, u1, v1: (ix0 + v0, iy0 + offset + u0, ix0 + v1, iy0 + offset + u1)
    if side == 1:
        return lambda u0, v0, u1, v1: (ix0 + offset + u0, iy0 + v0, ix0 + offset + u1, iy0 + v1)
    if side == 2:
        return lambda u0, v0, u1, v1: (ix1 - v1, iy0 + offset + u0, ix1 - v0, iy0 + offset + u1)
    return lambda u0, v0, u1, v1: (ix0 + offset + u0, iy1 - v1, ix0 + offset + u1, iy1 - v0)


def _desk_islands(rng, interior: Rect, zones: list[Rect], others: list[Rect], gap: int) -> list[list[tuple[Rect, float, str]]]:
    """Open-plan desk islands: rows of 2-3 desks back to back with a screen between them, on a
    grid with 1.4-2.0 m aisles and 0.9-1.2 m along the walls."""
    per_side, width, depth = int(rng.integers(2, 4)), _uc(rng, 1.4, 1.6), _uc(rng, 0.7, 0.8)
    length, island_depth = per_side * width, 2 * depth + 1
    aisle_u, aisle_v, margin = _uc(rng, 1.4, 2.0), _uc(rng, 1.5, 2.0), _uc(rng, 0.9, 1.2)
    ix0, iy0, ix1, iy1 = interior[0] + margin, interior[1] + margin, interior[2] - margin, interior[3] - margin
    along_x = ix1 - ix0 >= iy1 - iy0
    w, d = (length, island_depth) if along_x else (island_depth, length)
    gu, gv = (aisle_u, aisle_v) if along_x else (aisle_v, aisle_u)
    cols, rows = (ix1 - ix0 + gu) // (w + gu), (iy1 - iy0 + gv) // (d + gv)
    if cols < 1 or rows < 1:
        return []
    x_start = ix0 + (ix1 - ix0 - cols * w - (cols - 1) * gu) // 2
    y_start = iy0 + (iy1 - iy0 - rows * d - (rows - 1) * gv) // 2
    heights = [_part(rng, 0, 0, 0, 0, label)[4] for label in ("desk", "partition", "desk")]
    islands = []
    for r in range(rows):
        for c in range(cols):
            x, y = x_start + c * (w + gu), y_start + r * (d + gv)
            if along_x:
                rects = [(x, y, x + w, y + depth), (x, y + depth, x + w, y + depth + 1), (x, y + depth + 1, x + w, y + d)]
            else:
                rects = [(x, y, x + depth, y + d), (x + depth, y, x + depth + 1, y + d), (x + depth + 1, y, x + w, y + d)]
            if all(_separation((x, y, x + w, y + d), z) >= 0 for z in zones) and all(_separation((x, y, x + w, y + d), o) >= gap for o in others):
                islands.append([(rect, h, label) for rect, h, label in zip(rects, heights, ("desk", "partition", "desk"))])
    return islands


def _furnish(rng, plan: _Plan, structure: _Structure, kind: str, cfg: ProcgenConfig) -> list[_Placed]:
    gap = _c(cfg.furniture_gap)
    has_kitchen = any(room.name == "kitchen" for room in plan.rooms)
    placed: list[_Placed] = []
    for r, room in enumerate(plan.rooms):
        interior = structure.interiors[r]
        zones = [z for z in structure.zones if _separation(z, interior) < 0]
        others: list[Rect] = []
        if room.name == "open_plan":  # the desks are the point of an open plan: they go first
            for parts in _desk_islands(rng, interior, zones, others, gap):
                placed.append(_Placed(r, parts))
                others.append(placed[-1].rect)
        size = ((interior[2] - interior[0]) * CELL, (interior[3] - interior[1]) * CELL)
        for k, group in enumerate(_programme(rng, room.name, size, kind, has_kitchen)):
            attempts = 24 if k == 0 else 8  # the room's main piece (bed, sofa, desk) tries harder
            parts = _try_place(rng, group, interior, zones, others, gap, attempts)
            if parts is None and len(group.parts) > 1:  # without its optional parts, then
                u0, v0, u1, v1, height, label = group.parts[0]
                alone = _Group([(0, 0, u1 - u0, v1 - v0, height, label)], group.where)
                parts = _try_place(rng, alone, interior, zones, others, gap, attempts)
            if parts is not None:
                placed.append(_Placed(r, parts))
                others.append(placed[-1].rect)
    return placed


# ---------------------------------------------------------------------------------------------
# Check and repair


def _grid(plan: _Plan, walls: list[Rect], wall_height: float) -> np.ndarray:
    grid = np.full((plan.depth, plan.width), wall_height, dtype=np.float32)
    for room in plan.rooms:
        x0, y0, x1, y1 = room.rect
        grid[y0:y1, x0:x1] = 0.0
    for x0, y0, x1, y1 in walls:
        grid[max(y0, 0):y1, max(x0, 0):x1] = wall_height
    return grid


def _with_furniture(base: np.ndarray, placed: list[_Placed]) -> np.ndarray:
    grid = base.copy()
    for group in placed:
        for (x0, y0, x1, y1), height, _ in group.parts:
            window = grid[y0:y1, x0:x1]
            np.maximum(window, np.float32(height), out=window)
    return grid


def _problems(grid: np.ndarray, structure: _Structure, radius: float) -> np.ndarray | None:
    """Cells that show the layout is not passable for a disc of ``radius``: inflated free space
    outside its largest component, rooms with no floor in that component, blocked doors."""
    free = inflated_free_space(grid, CELL, radius)
    labels, n = ndimage.label(free)
    if n == 0:
        raise RuntimeError("procgen: the layout has no free space at all")
    main = 1 + int(np.argmax(np.bincount(labels.ravel())[1:]))
    reached = labels == main
    bad = free & ~reached
    for x0, y0, x1, y1 in structure.interiors:
        if not reached[y0:y1, x0:x1].any():
            bad[y0:y1, x0:x1] = True
    for x0, y0, x1, y1 in structure.doors:
        if not reached[y0:y1, x0:x1].any():
            bad[y0:y1, x0:x1] = True
    return bad if bad.any() else None


def _repair(base: np.ndarray, structure: _Structure, placed: list[_Placed], cfg: ProcgenConfig) -> None:
    """Drop optional parts, then whole groups, next to where the inflated free space is broken,
    latest placed first, until it is one component reaching every room and door."""
    reach = _c(cfg.clearance_radius) + 2
    while True:
        grid = _with_furniture(base, placed)
        bad = _problems(grid, structure, cfg.clearance_radius)
        if bad is None:
            return
        near = [
            k for k, g in enumerate(placed)
            if bad[max(g.rect[1] - reach, 0):g.rect[3] + reach, max(g.rect[0] - reach, 0):g.rect[2] + reach].any()
        ]
        if not near:
            raise RuntimeError("procgen: walls alone split the free space (a generator bug)")
        culprit = placed[near[-1]]
        if len(culprit.parts) > 1:
            culprit.parts.pop()
        else:
            placed.pop(near[-1])


# ---------------------------------------------------------------------------------------------
# The entry point


def generate_layout(seed: int, kind: str = "home", config: ProcgenConfig | None = None) -> Layout:
    """The layout of ``kind`` ('home', 'office', 'open_office', or 'mixed') grown from ``seed``.

    The same seed and kind always give the same layout; ``Layout.kind`` is the concrete kind, so
    ``generate_layout(layout.seed, layout.kind)`` rebuilds it ('office' and 'mixed' pick a concrete
    kind from the seed: :func:`kind_for_seed`, :func:`office_kind_for_seed`).
    """
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise InputError("generate_layout", "seed", "an integer >= 0", seed)
    cfg = config or ProcgenConfig()
    concrete = resolve_kind(int(seed), kind)
    rng = np.random.default_rng([int(seed), _KIND_STREAM[concrete]])
    plan = _orient(rng, _PLANNERS[concrete](rng, cfg))
    structure = _build_structure(rng, plan, cfg)
    placed = _furnish(rng, plan, structure, concrete, cfg)
    _repair(_grid(plan, structure.walls, cfg.wall_height), structure, placed, cfg)
    beds = {group.room for group in placed for _, _, label in group.parts if label == "bed"}
    for r, room in enumerate(plan.rooms):
        if room.name == "bedroom" and r not in beds:
            room.name = "study"  # too small for a bed once the doors are clear

    def metres(rect: Rect) -> tuple[float, float, float, float]:
        x0, y0, x1, y1 = rect
        return (round(max(x0, 0) * CELL, 2), round(max(y0, 0) * CELL, 2),
                round(min(x1, plan.width) * CELL, 2), round(min(y1, plan.depth) * CELL, 2))

    boxes = [Box(*metres(w), cfg.wall_height, "wall") for w in structure.walls]
    boxes += [Box(*metres(rect), height, label) for group in placed for rect, height, label in group.parts]
    return Layout(
        kind=concrete,
        seed=int(seed),
        width=round(plan.width * CELL, 2),
        depth=round(plan.depth * CELL, 2),
        boxes=tuple(boxes),
        rooms=tuple((room.name, *metres(room.rect)) for room in plan.rooms),
        wall_height=cfg.wall_height,
        doors=tuple(metres(d) for d in structure.doors),
    )


# ---------------------------------------------------------------------------------------------
# A picture of the layouts (``huma layouts --out``)


def plot_gallery(layouts: list[Layout], path: str | Path, columns: int = 3) -> None:
    """A PNG of the layouts' height grids (floor dark, walls bright) with room names."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.patheffects as effects
    import matplotlib.pyplot as plt

    rows = math.ceil(len(layouts) / columns)
    fig, axes = plt.subplots(rows, columns, figsize=(5.2 * columns, 4.4 * rows), squeeze=False, layout="constrained")
    for ax in axes.flat[len(layouts):]:
        ax.axis("off")
    image = None
    for ax, layout in zip(axes.flat, layouts):
        grid, (ox, oy) = layout.rasterize()
        extent = (ox, ox + grid.shape[1] * CELL, oy, oy + grid.shape[0] * CELL)
        image = ax.imshow(grid, origin="lower", extent=extent, cmap="viridis", vmin=0.0, vmax=layout.wall_height)
        for name, x0, y0, x1, y1 in layout.rooms:
            text = ax.text((x0 + x1) / 2, (y0 + y1) / 2, name.replace("_", " "), fontsize=6, color="white", ha="center", va="center")
            text.set_path_effects([effects.withStroke(linewidth=1.5, foreground="black")])
        ax.set_title(f"{layout.kind} seed {layout.seed}: {layout.area:.0f} m², {len(layout.rooms)} rooms", fontsize=9)
        ax.set_xlabel("x (m)", fontsize=7)
        ax.set_ylabel("y (m)", fontsize=7)
        ax.tick_params(labelsize=6)
    fig.colorbar(image, ax=axes.ravel().tolist(), shrink=0.6, label="obstacle height (m)")
    fig.savefig(path, dpi=110)
    plt.close(fig)
