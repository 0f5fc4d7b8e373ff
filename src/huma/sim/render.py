"""Depth, RGB and top-down rendering of a 2.5-D scene with humans, in numba.

Each image column casts one horizontal ray and walks the height grid cell by cell (an exact
Amanatides–Woo DDA, so grid-aligned boxes give exact ray-box answers). Humans are analytic
vertical cylinders. Because obstacles stand on the floor (no overhangs), the still-unresolved
pixels of a column are always one contiguous band: the floor and obstacles resolve it from the
bottom, the ceiling from the top. Depth is z-depth along the optical axis (the ray parameter has a
forward component of 1), as Habitat's depth sensor reports, clipped to ``max_depth``.

Rays jump across squares of uniform height (``Scene.free_skip``): across free space nothing can
be hit, and across one block of furniture only its top face and the ceiling can, so a single
surface event covers the whole span. This is exact, and it is what makes furnished rooms fast.

The camera follows Falcon's depth sensor: pinhole, 90° HFOV, 1.25 m above the floor, zero pitch,
range 0–10 m. A per-pixel surface id feeds the flat-shaded RGB image.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np
from numba import njit, prange

# surface ids of the label image
FLOOR, CEILING, WALL, FURNITURE, FURNITURE_TOP, HUMAN, FAR = 0, 1, 2, 3, 4, 5, 6
WALL_MIN_HEIGHT = 2.0  # obstacles at least this tall are drawn as walls
PALETTE = np.array(
    [
        [150, 140, 125],  # floor
        [235, 235, 240],  # ceiling
        [200, 205, 215],  # wall
        [140, 90, 50],  # furniture side
        [185, 130, 80],  # furniture top
        [210, 60, 60],  # human
        [0, 0, 0],  # beyond range
    ],
    dtype=np.float32,
)


@dataclass(frozen=True)
class DepthCamera:
    """A pinhole depth/RGB camera on the robot (Falcon: 256² in, 90° HFOV, 1.25 m, 0–10 m)."""

    width: int = 128
    height: int = 128
    hfov_deg: float = 90.0
    height_m: float = 1.25
    max_depth: float = 10.0

    def __post_init__(self) -> None:
        if self.width < 1 or self.height < 1:
            raise ValueError(f"camera size must be positive, got {self.width}x{self.height}")
        if not 0 < self.hfov_deg < 180:
            raise ValueError(f"camera hfov_deg must be in (0, 180), got {self.hfov_deg}")

    @cached_property
    def column_slopes(self) -> np.ndarray:
        """Horizontal ray slope per column (positive to the right), per unit forward."""
        f = (self.width / 2) / np.tan(np.radians(self.hfov_deg) / 2)
        return ((np.arange(self.width) + 0.5 - self.width / 2) / f).astype(np.float64)

    @cached_property
    def row_slopes(self) -> np.ndarray:
        """Vertical ray slope per row (positive up, row 0 at the top), square pixels."""
        f = (self.width / 2) / np.tan(np.radians(self.hfov_deg) / 2)
        return ((self.height / 2 - (np.arange(self.height) + 0.5)) / f).astype(np.float64)


@njit(cache=True, inline="always")
def ray_circle(px, py, dx, dy, cx, cy, r):
    """Entry and exit parameters (t0 >= 0, t1) of the ray p + t·d through a circle; t1 <= 0: miss."""
    ox = px - cx
    oy = py - cy
    a = dx * dx + dy * dy
    b = 2.0 * (ox * dx + oy * dy)
    c = ox * ox + oy * oy - r * r
    disc = b * b - 4.0 * a * c
    if disc < 0.0:
        return 0.0, -1.0
    sq = np.sqrt(disc)
    return max((-b - sq) / (2.0 * a), 0.0), (-b + sq) / (2.0 * a)


@njit(cache=True, inline="always")
def _resolve(depth, label, shade, col, r, t, lab, sh):
    depth[col, r] = t  # buffers are column-major (W, H): a column is contiguous in memory
    if label is not None:  # depth-only renders pass None: numba prunes this at compile time
        label[col, r] = lab
        shade[col, r] = sh


@njit(cache=True, inline="always")
def _surface_event(depth, label, shade, col, rows_up, cam_h, ceil_h, top, bot, t_side, t_exit, h, lab, sh, max_depth):
    """Resolve the band [top, bot] of column ``col`` for a surface met at ``t_side``.

    First the floor and ceiling pixels whose hits come before ``t_side``, then the side face of an
    obstacle of height ``h`` (pixels below ``h`` at ``t_side``), then its top face if the camera
    looks down on it before ``t_exit``. Returns the new band.
    """
    # floor (from the bottom) and ceiling (from the top) before this surface
    while bot >= top and rows_up[bot] < 0.0:
        tf = cam_h / (-rows_up[bot])
        if tf > t_side:
            break
        _resolve(depth, label, shade, col, bot, min(tf, max_depth), 0, 1.0)
        bot -= 1
    while top <= bot and rows_up[top] > 0.0:
        tc = (ceil_h - cam_h) / rows_up[top]
        if tc > t_side:
            break
        _resolve(depth, label, shade, col, top, min(tc, max_depth), 1, 1.0)
        top += 1
    if h <= 0.0:
        return top, bot
    # side face: z(t_side) = cam_h + t_side * slope < h
    while bot >= top and cam_h + t_side * rows_up[bot] < h:
        _resolve(depth, label, shade, col, bot, t_side, lab, sh)
        bot -= 1
    # top face: seen from above when z drops below h inside the obstacle
    if h < cam_h:
        while bot >= top and rows_up[bot] < 0.0:
            tt = (h - cam_h) / rows_up[bot]
            if tt > t_exit:
                break
            _resolve(depth, label, shade, col, bot, tt, lab + 1 if lab == 3 else lab, 1.0)
            bot -= 1
    return top, bot


@njit(cache=True)
def _render_into(
    depth, label, shade, height, skip, res, ox, oy, ceil_h, x, y, yaw, cam_h, max_depth,
    cols_right, rows_up, humans, human_r, human_h,
):
    n_rows = rows_up.shape[0]
    rows, cols = height.shape
    fx, fy = np.cos(yaw), np.sin(yaw)
    rx, ry = np.sin(yaw), -np.cos(yaw)  # right vector
    n_h = humans.shape[0]
    h_enter = np.empty(n_h)
    h_exit = np.empty(n_h)
    # a ray's forward coordinate is its parameter t >= 0, so a person wholly behind the image
    # plane (or beyond the range) is never hit: skip them once per frame, not once per column
    visible = np.empty(n_h, np.uint8)
    for k in range(n_h):
        ahead = (humans[k, 0] - x) * fx + (humans[k, 1] - y) * fy
        visible[k] = 1 if -human_r < ahead < max_depth + human_r else 0
    for c in range(cols_right.shape[0]):
        dx = fx + cols_right[c] * rx
        dy = fy + cols_right[c] * ry
        # human cylinders along this ray: |p + t d - h|^2 = r^2
        n_hit = 0
        for k in range(n_h):
            if visible[k] == 0:
                continue
            t0, t1 = ray_circle(x, y, dx, dy, humans[k, 0], humans[k, 1], human_r)
            if t1 <= 0.0:
                continue
            # insertion sort by entry distance
            pos = n_hit
            while pos > 0 and h_enter[pos - 1] > t0:
                h_enter[pos] = h_enter[pos - 1]
                h_exit[pos] = h_exit[pos - 1]
                pos -= 1
            h_enter[pos] = t0
            h_exit[pos] = t1
            n_hit += 1
        next_h = 0
        top = 0
        bot = n_rows - 1
        # DDA over the grid, in units of the ray parameter t (forward depth)
        gx = (x - ox) / res
        gy = (y - oy) / res
        j = int(np.floor(gx))
        i = int(np.floor(gy))
        step_j = 1 if dx > 0 else -1
        step_i = 1 if dy > 0 else -1
        inv_dx = 1e30 if abs(dx) < 1e-12 else abs(res / dx)
        inv_dy = 1e30 if abs(dy) < 1e-12 else abs(res / dy)
        nx_edge = (j + 1 - gx) if dx > 0 else (gx - j)
        ny_edge = (i + 1 - gy) if dy > 0 else (gy - i)
        t_max_x = nx_edge * inv_dx
        t_max_y = ny_edge * inv_dy
        t_enter = 0.0
        face_x = True
        while top <= bot:
            t_exit = min(t_max_x, t_max_y)
            while next_h < n_hit and h_enter[next_h] <= t_enter and top <= bot:
                if h_enter[next_h] < max_depth:
                    top, bot = _surface_event(
                        depth, label, shade, c, rows_up, cam_h, ceil_h, top, bot,
                        h_enter[next_h], h_exit[next_h], human_h, 5, 0.9, max_depth,
                    )
                next_h += 1
            if t_enter >= max_depth:
                break
            inside = 0 <= i < rows and 0 <= j < cols
            h = height[i, j] if inside else ceil_h + 1.0  # outside the map: a wall
            k = skip[i, j] - 1 if inside else 0
            if k >= 1:
                # every cell within k of this one has this cell's height (free space, or one
                # block of furniture): jump to where the ray leaves that square, then restart
                # the DDA there. Exact: inside a uniform block only the top face and the
                # ceiling can resolve pixels, and one event over [t_enter, t_jump] does both.
                bx = ox + ((j + k + 1) if dx > 0 else (j - k)) * res
                by = oy + ((i + k + 1) if dy > 0 else (i - k)) * res
                tx = (bx - x) / dx if abs(dx) > 1e-12 else 1e30
                ty = (by - y) / dy if abs(dy) > 1e-12 else 1e30
                t_jump = min(tx, ty) - 1e-7
                if next_h < n_hit and h_enter[next_h] < t_jump:
                    t_jump = h_enter[next_h]  # a person inside the span: never draw past them
                if t_jump > t_exit:
                    if h > 0.0:
                        top, bot = _surface_event(
                            depth, label, shade, c, rows_up, cam_h, ceil_h, top, bot,
                            t_enter, t_jump, h, 2 if h >= WALL_MIN_HEIGHT else 3, 0.8 if face_x else 1.0,
                            max_depth,
                        )
                    t_enter = t_jump
                    gx = (x + t_enter * dx - ox) / res
                    gy = (y + t_enter * dy - oy) / res
                    j = int(np.floor(gx))
                    i = int(np.floor(gy))
                    t_max_x = t_enter + ((j + 1 - gx) if dx > 0 else (gx - j)) * inv_dx
                    t_max_y = t_enter + ((i + 1 - gy) if dy > 0 else (gy - i)) * inv_dy
                    continue
            if h > 0.0:
                lab = 2 if h >= WALL_MIN_HEIGHT else 3
                sh = 0.8 if face_x else 1.0
                top, bot = _surface_event(
                    depth, label, shade, c, rows_up, cam_h, ceil_h, top, bot,
                    t_enter, t_exit, h, lab, sh, max_depth,
                )
                if not inside:
                    break
            if t_max_x < t_max_y:
                t_enter = t_max_x
                t_max_x += inv_dx
                j += step_j
                face_x = True
            else:
                t_enter = t_max_y
                t_max_y += inv_dy
                i += step_i
                face_x = False
        # humans beyond the walk, then floor/ceiling up to max range, then far
        while next_h < n_hit and top <= bot and h_enter[next_h] < max_depth:
            top, bot = _surface_event(
                depth, label, shade, c, rows_up, cam_h, ceil_h, top, bot,
                h_enter[next_h], h_exit[next_h], human_h, 5, 0.9, max_depth,
            )
            next_h += 1
        if top <= bot:
            top, bot = _surface_event(
                depth, label, shade, c, rows_up, cam_h, ceil_h, top, bot,
                max_depth, max_depth, 0.0, 6, 1.0, max_depth,
            )
        for r in range(top, bot + 1):
            _resolve(depth, label, shade, c, r, max_depth, 6, 1.0)


@njit(cache=True, parallel=True)
def _render_depth_batch(depth, height, skip, res, ox, oy, ceil_h, poses, cam_h, max_depth,
                        cols_right, rows_up, humans, counts, human_r, human_h):
    for b in prange(poses.shape[0]):
        _render_into(
            depth[b], None, None, height, skip, res, ox, oy, ceil_h, poses[b, 0], poses[b, 1], poses[b, 2],
            cam_h, max_depth, cols_right, rows_up, humans[b, : counts[b]], human_r, human_h,
        )


def _frame(depth, label, shade, scene, camera, x, y, yaw, humans_xy, human_radius, human_height):
    """Render one frame into the column-major buffers (label and shade None: depth only)."""
    humans = np.ascontiguousarray(np.asarray(humans_xy, dtype=np.float64).reshape(-1, 2))
    _render_into(
        depth, label, shade, scene.height, scene.free_skip, scene.resolution, scene.origin[0], scene.origin[1],
        scene.ceiling_height, float(x), float(y), float(yaw), camera.height_m, camera.max_depth,
        camera.column_slopes, camera.row_slopes, humans, human_radius, human_height,
    )


def render(scene, camera: DepthCamera, x: float, y: float, yaw: float,
           humans_xy: np.ndarray, human_radius: float = 0.3, human_height: float = 1.7):
    """Render (depth metres float32 (H, W), label uint8 (H, W), shade float32 (H, W))."""
    depth = np.empty((camera.width, camera.height), dtype=np.float32)
    label = np.empty((camera.width, camera.height), dtype=np.uint8)
    shade = np.empty((camera.width, camera.height), dtype=np.float32)
    _frame(depth, label, shade, scene, camera, x, y, yaw, humans_xy, human_radius, human_height)
    return depth.T, label.T, shade.T


def render_depth(scene, camera: DepthCamera, x, y, yaw, humans_xy, human_radius=0.3, human_height=1.7):
    """Depth in metres, float32 (H, W): the contract every scene backend provides."""
    depth = np.empty((camera.width, camera.height), dtype=np.float32)
    _frame(depth, None, None, scene, camera, x, y, yaw, humans_xy,
           human_radius, human_height)
    return depth.T


def render_depth_batch(scene, camera: DepthCamera, poses: np.ndarray, humans: np.ndarray, counts: np.ndarray,
                       human_radius=0.3, human_height=1.7) -> np.ndarray:
    """Depth for B poses in one scene (numba ``prange`` over cores): (B, H, W) metres."""
    b = len(poses)
    depth = np.empty((b, camera.width, camera.height), dtype=np.float32)
    _render_depth_batch(
        depth, scene.height,
        scene.free_skip, scene.resolution, scene.origin[0], scene.origin[1],
        scene.ceiling_height, np.ascontiguousarray(poses, dtype=np.float64), camera.height_m, camera.max_depth,
        camera.column_slopes, camera.row_slopes, np.ascontiguousarray(humans, dtype=np.float64),
        np.asarray(counts, dtype=np.int64), human_radius, human_height,
    )
    return depth.transpose(0, 2, 1)


def shade_rgb(depth: np.ndarray, label: np.ndarray, shade: np.ndarray,
              max_depth: float = DepthCamera.max_depth) -> np.ndarray:
    """Flat-shaded RGB from the label image: walls, floor, furniture and people stay distinct.

    Face orientation (x- vs y-facing walls) and a gentle distance fog give shape cues.
    """
    base = PALETTE[label]
    fog = 1.0 - 0.45 * np.clip(depth / max_depth, 0.0, 1.0)
    rgb = base * (shade * fog)[..., None]
    return np.clip(rgb, 0, 255).astype(np.uint8)
