"""A light software renderer for the quadenv environments: numpy only, no GUI or OpenGL.

:class:`Renderer` draws one RGB frame (``uint8``, shape ``(height, width, 3)``) of the vehicle and
its task: the target point, the checkpoint course, a trail of recent positions and the wind force.

Camera
    A fixed oblique orthographic camera looks at the centre of a viewed cube of half-size
    ``view_extent`` [m]: from azimuth -60 degrees (measured from inertial +x towards +y) and
    elevation 30 degrees, inertial z up. Inertial +x runs to the right and slightly towards the
    viewer, +y away from the viewer and to the right, +z straight up the screen. The cube is
    scaled to fit the frame. Its centre is the centre of the checkpoint course's bounding box when
    a course is given, else the target, else the origin.
Ground
    The floor is the plane z = 0 when it lies inside the viewed cube, else the cube's bottom face.
    It carries a grid anchored to round inertial coordinates, the +x (red), +y (green) and +z
    (blue) axes from the floor's corner of lowest x and y, the vehicle's shadow (its arms projected
    straight down) and a drop line from the vehicle to the floor.
Vehicle
    The four arms and rotors (rotor 1 on body +x, 2 on -y, 3 on -x, 4 on +y,
    :mod:`quadenv.sim.conventions`), oriented by ``R_IB`` of
    :func:`quadenv.sim.dynamics.rotation_matrix` and drawn ``vehicle_scale`` times their true size
    so the vehicle reads at room scale. Rotors are their projected discs (ellipses when tilted); the
    front arm and rotor 1 are orange, the other rotors blue. Arms are drawn far to near.
Top-down inset
    A small plan view (x right, y up, the same centre and extent) in the top-right corner shows the
    course, trail, target and vehicle heading without the depth ambiguity of the oblique view.

Everything outside the image is clipped; a vehicle far out of view draws nothing and never raises.
:meth:`Renderer.project` and :meth:`Renderer.project_top` give the pixel coordinates of inertial
points in the two views, and :attr:`Renderer.colors` names every colour, so a frame can be read
back by a program (the tests do).
"""

from __future__ import annotations

import functools
import math
import types

import numpy as np

from quadenv.sim.conventions import ETA, POS, ROTOR_POSITIONS_B, STATE_SIZE
from quadenv.sim.dynamics import rotation_matrix
from quadenv.sim.params import QuadParams

AZIMUTH_DEG = -60.0  # camera direction from the view centre, from +x towards +y
ELEVATION_DEG = 30.0  # camera height above the horizontal
WIND_SCALE = 1.0  # length of the wind arrow [m] per newton of wind force

# Every element has its own exact colour (RGB), so pixels can be attributed to what drew them.
COLORS = types.MappingProxyType(
    {
        "background": (28, 30, 36),
        "grid": (52, 56, 64),
        "floor_edge": (84, 90, 100),
        "axis_x": (205, 70, 70),
        "axis_y": (70, 185, 80),
        "axis_z": (80, 125, 225),
        "shadow": (14, 15, 18),
        "drop_line": (112, 114, 124),
        "arm": (205, 205, 212),
        "front": (255, 128, 24),
        "rotor": (110, 170, 255),
        "hub": (245, 245, 245),
        "target": (60, 230, 120),
        "course": (72, 82, 98),
        "checkpoint": (90, 205, 230),
        "checkpoint_current": (255, 215, 0),
        "checkpoint_reached": (96, 104, 116),
        "trail": (225, 90, 225),
        "wind": (250, 245, 140),
        "inset_background": (18, 19, 24),
        "inset_border": (120, 125, 136),
    }
)


# ----------------------------------------------------------------------------------------------
# Drawing primitives. A clip rectangle is (x0, y0, x1, y1) in integer pixels, inclusive; pixel
# coordinates are (u, v) = (column, row) floats, the centre of pixel (i, j) at (j, i).


def _clip_segments(a, b, rect):
    """Liang-Barsky clipping of segments a -> b (S, 2) to rect: the kept parts and a mask (S,).

    Called under ``np.errstate(all="ignore")``: far-away or degenerate segments divide by zero.
    """
    x0, y0, x1, y1 = rect
    inside = (a[:, 0] >= x0) & (a[:, 0] <= x1) & (a[:, 1] >= y0) & (a[:, 1] <= y1)
    inside &= (b[:, 0] >= x0) & (b[:, 0] <= x1) & (b[:, 1] >= y0) & (b[:, 1] <= y1)
    if inside.all():  # the usual case, and NaN fails every comparison
        return a, b, inside
    d = b - a
    keep = np.isfinite(a).all(axis=1) & np.isfinite(b).all(axis=1)
    t_enter, t_leave = np.zeros(len(a)), np.ones(len(a))
    for p, q in (
        (-d[:, 0], a[:, 0] - x0),
        (d[:, 0], x1 - a[:, 0]),
        (-d[:, 1], a[:, 1] - y0),
        (d[:, 1], y1 - a[:, 1]),
    ):
        keep &= (p != 0) | (q >= 0)
        t = q / p
        t_enter = np.where(p < 0, np.maximum(t_enter, t), t_enter)
        t_leave = np.where(p > 0, np.minimum(t_leave, t), t_leave)
    keep &= t_enter <= t_leave
    a_kept = a[keep] + t_enter[keep, None] * d[keep]
    b_kept = a[keep] + t_leave[keep, None] * d[keep]
    return a_kept, b_kept, keep


@functools.cache
def _offsets(thickness):
    r = np.arange(-((thickness - 1) // 2), thickness // 2 + 1)
    du, dv = np.meshgrid(r, r)
    return du.ravel(), dv.ravel()


def _draw_lines(img, a, b, colors, rect, thickness=1):
    """Segments a -> b (S, 2) [px] in colours (S, 3) or (3,), ``thickness`` px wide, clipped."""
    a = np.asarray(a, dtype=np.float64).reshape(-1, 2)
    b = np.asarray(b, dtype=np.float64).reshape(-1, 2)
    colors = np.asarray(colors, dtype=np.uint8)
    a, b, keep = _clip_segments(a, b, rect)
    if len(a) == 0:
        return
    per_segment = colors.ndim == 2
    d = b - a
    n = np.ceil(np.abs(d).max(axis=1)).astype(np.int64) + 1  # samples per segment, <= 1 px apart
    seg = np.repeat(np.arange(len(a)), n)
    k = np.arange(n.sum()) - np.repeat(np.cumsum(n) - n, n)
    t = (k / np.maximum(n - 1, 1)[seg])[:, None]
    pts = np.rint(a[seg] + t * d[seg]).astype(np.int64)  # (N, 2)
    colors = colors[keep][seg] if per_segment else colors
    _stamp(img, pts[:, 0], pts[:, 1], colors, rect, *_offsets(thickness))


def _draw_polyline(img, pts, color, rect, thickness=1):
    pts = np.asarray(pts, dtype=np.float64)
    if len(pts) >= 2:
        _draw_lines(img, pts[:-1], pts[1:], color, rect, thickness)


@functools.cache
def _disc_offsets(r_out, r_in=-1.0):
    r = math.ceil(r_out)
    du, dv = np.meshgrid(np.arange(-r, r + 1), np.arange(-r, r + 1))
    d2 = du**2 + dv**2
    mask = (d2 <= r_out * (r_out + 0.8)) & (d2 > r_in * (r_in + 0.8))
    return du[mask], dv[mask]


def _draw_discs(img, centres, colors, rect, r_out, r_in=-1.0):
    """Filled discs (or rings, with an inner radius r_in) of radius r_out [px] at centres (D, 2)."""
    centres = np.asarray(centres, dtype=np.float64).reshape(-1, 2)
    colors = np.asarray(colors, dtype=np.uint8)
    x0, y0, x1, y1 = rect
    near = (
        (centres[:, 0] >= x0 - r_out - 1)
        & (centres[:, 0] <= x1 + r_out + 1)
        & (centres[:, 1] >= y0 - r_out - 1)
        & (centres[:, 1] <= y1 + r_out + 1)
    )  # NaN fails every comparison
    if not near.any():
        return
    c = np.rint(centres[near]).astype(np.int64)
    colors = colors[near] if colors.ndim == 2 else colors
    _stamp(img, c[:, 0], c[:, 1], colors, rect, *_disc_offsets(float(r_out), float(r_in)))


def _stamp(img, u, v, colors, rect, du, dv):
    """Set the pixels (u + du, v + dv) for every point and offset, inside rect.

    colors is one colour (3,) or one per point (N, 3).
    """
    x0, y0, x1, y1 = rect
    uu = (u[:, None] + du[None, :]).ravel()
    vv = (v[:, None] + dv[None, :]).ravel()
    inside = (uu >= x0) & (uu <= x1) & (vv >= y0) & (vv <= y1)
    flat = (vv * img.shape[1] + uu)[inside]
    if colors.ndim == 2:
        colors = np.repeat(colors, len(du), axis=0)[inside]
    img.reshape(-1, 3)[flat] = colors


# ----------------------------------------------------------------------------------------------
# Argument checks.


def _points(value, name, allow_empty=True):
    """value as a finite (N, 3) float array; ValueError naming the argument otherwise."""
    arr = np.asarray(value, dtype=np.float64)
    if arr.ndim != 2 or arr.shape[1] != 3:
        raise ValueError(f"{name} must have shape (N, 3), got {arr.shape}")
    if not allow_empty and len(arr) == 0:
        raise ValueError(f"{name} must hold at least one point")
    if not np.isfinite(arr).all():
        raise ValueError(f"{name} must be finite")
    return arr


def _vector3(value, name):
    arr = np.asarray(value, dtype=np.float64)
    if arr.shape != (3,):
        raise ValueError(f"{name} must have shape (3,), got {arr.shape}")
    if not np.isfinite(arr).all():
        raise ValueError(f"{name} must be finite")
    return arr


def _positive(value, name):
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise ValueError(f"{name} must be a positive number, got {value!r}")
    if not (math.isfinite(value) and value > 0):
        raise ValueError(f"{name} must be a positive finite number, got {value!r}")
    return float(value)


def _nice_step(raw):
    """The smallest of 1, 2, 5 times a power of ten that is at least raw."""
    base = 10.0 ** math.floor(math.log10(raw))
    for f in (1.0, 2.0, 5.0, 10.0):
        if f * base >= raw * (1 - 1e-9):
            return f * base
    return 10.0 * base  # pragma: no cover


class Renderer:
    """Draws RGB frames of a quadcopter and its task; see the module docstring for the picture.

    Arguments
        width, height: frame size [px], at least 32 each.
        view_extent: half-size [m] of the viewed cube around the view centre; ``None`` picks it
            per frame from the course (its half span plus 0.75 m, at least 1 m) or, without a
            course, 2 m.
        arm_length: the vehicle's arm length l [m] (Table 1 by default).
        vehicle_scale: how many times its true size the vehicle is drawn.
        inset: draw the top-down inset (only in frames at least 120 px on their short side).

    The renderer holds no state of the scene: the same arguments give the same frame.
    """

    colors = COLORS

    def __init__(
        self,
        width: int = 480,
        height: int = 480,
        view_extent: float | None = None,
        *,
        arm_length: float = QuadParams().l,
        vehicle_scale: float = 3.0,
        inset: bool = True,
    ) -> None:
        for name, value in (("width", width), ("height", height)):
            if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 32:
                raise ValueError(f"{name} must be an integer of at least 32, got {value!r}")
        self.width = int(width)
        self.height = int(height)
        self.view_extent = None if view_extent is None else _positive(view_extent, "view_extent")
        self.arm_length = _positive(arm_length, "arm_length")
        self.vehicle_scale = _positive(vehicle_scale, "vehicle_scale")

        az, el = math.radians(AZIMUTH_DEG), math.radians(ELEVATION_DEG)
        self._toward_camera = np.array(
            [math.cos(el) * math.cos(az), math.cos(el) * math.sin(az), math.sin(el)]
        )
        forward = -self._toward_camera
        right = np.cross(forward, [0.0, 0.0, 1.0])
        self._right = right / np.linalg.norm(right)
        self._up = np.cross(self._right, forward)

        short = min(self.width, self.height)
        self._rect = (0, 0, self.width - 1, self.height - 1)
        margin = 0.04 * short
        # Pixels per metre and per metre of view extent: the whole cube fits the frame.
        self._scale_unit = min(
            (self.width / 2 - margin) / np.abs(self._right).sum(),
            (self.height / 2 - margin) / np.abs(self._up).sum(),
        )
        self._thick = 3 if short >= 240 else 2
        if inset and short >= 120:
            side = round(0.28 * short)
            pad = max(4, short // 80)
            x1 = self.width - 1 - pad
            self._inset = (x1 - side + 1, pad, x1, pad + side - 1)
        else:
            self._inset = None
        self._base_key = None
        self._base = None

    # ------------------------------------------------------------------------------------------
    # Views.

    @property
    def inset_rect(self) -> tuple[int, int, int, int] | None:
        """The top-down inset's pixel rectangle (u0, v0, u1, v1), inclusive, or None without it."""
        return self._inset

    def view(self, *, target=None, checkpoints=None) -> tuple[np.ndarray, float]:
        """The view centre (3,) [m] and half-size [m] that :meth:`draw` uses for these arguments."""
        target = None if target is None else _vector3(target, "target")
        checkpoints = None if checkpoints is None else _points(checkpoints, "checkpoints")
        return self._view(target, checkpoints)

    def _view(self, target, checkpoints):
        if checkpoints is not None and len(checkpoints) > 0:
            lo, hi = checkpoints.min(axis=0), checkpoints.max(axis=0)
            centre = (lo + hi) / 2
            auto = max(1.0, 0.5 * float((hi - lo).max()) + 0.75)
        elif target is not None:
            centre, auto = target.copy(), 2.0
        else:
            centre, auto = np.zeros(3), 2.0
        return centre, (auto if self.view_extent is None else self.view_extent)

    def project(self, points, *, target=None, checkpoints=None) -> np.ndarray:
        """Pixel coordinates (u right, v down) of inertial points (N, 3) or (3,) in the main view.

        ``target`` and ``checkpoints`` choose the view exactly as in :meth:`draw`.
        """
        centre, extent = self.view(target=target, checkpoints=checkpoints)
        pts = np.asarray(points, dtype=np.float64)
        if pts.shape[-1:] != (3,):
            raise ValueError(f"points must have shape (N, 3) or (3,), got {pts.shape}")
        return self._project(pts, centre, extent)

    def project_top(self, points, *, target=None, checkpoints=None) -> np.ndarray:
        """Pixel coordinates (u right, v down) of inertial points in the top-down inset.

        The inset is a plan view: inertial x to the right, y up.
        """
        if self._inset is None:
            raise ValueError("inset: this renderer draws no top-down inset")
        centre, extent = self.view(target=target, checkpoints=checkpoints)
        pts = np.asarray(points, dtype=np.float64)
        if pts.shape[-1:] != (3,):
            raise ValueError(f"points must have shape (N, 3) or (3,), got {pts.shape}")
        return self._project_top(pts, centre, extent)

    def _project(self, pts, centre, extent):
        s = self._scale_unit / extent
        with np.errstate(all="ignore"):
            d = pts - centre
            u = self.width / 2 + s * (d @ self._right)
            v = self.height / 2 - s * (d @ self._up)
        return np.stack([u, v], axis=-1)

    def _project_top(self, pts, centre, extent):
        x0, y0, x1, y1 = self._inset
        s = ((x1 - x0) / 2 - 3) / extent
        with np.errstate(all="ignore"):
            u = (x0 + x1) / 2 + s * (pts[..., 0] - centre[0])
            v = (y0 + y1) / 2 - s * (pts[..., 1] - centre[1])
        return np.stack([u, v], axis=-1)

    def _depth(self, pts):
        return pts @ self._toward_camera  # larger is nearer the camera

    @staticmethod
    def _floor_z(centre, extent):
        bottom = centre[2] - extent
        return 0.0 if bottom <= 0.0 <= centre[2] + extent else bottom

    # ------------------------------------------------------------------------------------------
    # The static background: floor grid, axes and the inset's panel, cached per view.

    def _background(self, centre, extent):
        key = (*centre.tolist(), extent)
        if key == self._base_key:
            return self._base
        img = np.empty((self.height, self.width, 3), dtype=np.uint8)
        img[:] = COLORS["background"]
        rect = self._rect
        cx, cy, _ = centre
        fz = self._floor_z(centre, extent)
        step = _nice_step(extent / 4)
        lo_x, hi_x = cx - extent, cx + extent
        lo_y, hi_y = cy - extent, cy + extent
        xs = np.arange(math.ceil(lo_x / step - 1e-9), math.floor(hi_x / step + 1e-9) + 1) * step
        ys = np.arange(math.ceil(lo_y / step - 1e-9), math.floor(hi_y / step + 1e-9) + 1) * step
        a = np.concatenate([np.c_[xs, np.full_like(xs, lo_y)], np.c_[np.full_like(ys, lo_x), ys]])
        b = np.concatenate([np.c_[xs, np.full_like(xs, hi_y)], np.c_[np.full_like(ys, hi_x), ys]])
        fa = np.c_[a, np.full(len(a), fz)]
        fb = np.c_[b, np.full(len(b), fz)]
        _draw_lines(
            img,
            self._project(fa, centre, extent),
            self._project(fb, centre, extent),
            COLORS["grid"],
            rect,
        )
        corners = np.array([[lo_x, lo_y, fz], [hi_x, lo_y, fz], [hi_x, hi_y, fz], [lo_x, hi_y, fz]])
        _draw_polyline(
            img, self._project(corners[[0, 1, 2, 3, 0]], centre, extent), COLORS["floor_edge"], rect
        )
        # Axes +x, +y, +z from the floor corner at the lowest x and y.
        origin = corners[0]
        ends = origin + (extent / 2.5) * np.eye(3)
        o_px = self._project(origin, centre, extent)
        e_px = self._project(ends, centre, extent)
        for i, name in enumerate(("axis_x", "axis_y", "axis_z")):
            _draw_lines(img, o_px, e_px[i], COLORS[name], rect, 2)
        if self._inset is not None:
            x0, y0, x1, y1 = self._inset
            img[y0 : y1 + 1, x0 : x1 + 1] = COLORS["inset_border"]
            img[y0 + 1 : y1, x0 + 1 : x1] = COLORS["inset_background"]
            # Plan-view axes: +x to the right, +y up, from the lower-left corner.
            n = (x1 - x0) // 5
            _draw_lines(img, (x0 + 3, y1 - 3), (x0 + 3 + n, y1 - 3), COLORS["axis_x"], self._inset)
            _draw_lines(img, (x0 + 3, y1 - 3), (x0 + 3, y1 - 3 - n), COLORS["axis_y"], self._inset)
        self._base_key, self._base = key, img
        return img

    # ------------------------------------------------------------------------------------------
    # The frame.

    def draw(
        self,
        state,
        *,
        target=None,
        checkpoints=None,
        current_checkpoint: int | None = None,
        trail=None,
        wind=None,
    ) -> np.ndarray:
        """One RGB frame, ``uint8`` of shape (height, width, 3).

        Arguments
            state: the 12-state ``[x, y, z, phi, theta, psi, vx, vy, vz, p, q, r]`` (finite).
            target: a point (3,) [m], drawn as a green disc in a ring.
            checkpoints: the course (K, 3) [m], rings joined by a faint polyline.
            current_checkpoint: index of the current checkpoint in 0..K (K: all reached); the
                current one is gold, reached ones are dimmed. Needs ``checkpoints``.
            trail: recent positions (T, 3) [m], oldest first, drawn as a magenta polyline.
            wind: the wind force (3,) [N, inertial], an arrow from the vehicle, 1 m per newton.
        """
        s = np.asarray(state, dtype=np.float64)
        if s.shape != (STATE_SIZE,):
            raise ValueError(f"state must have shape ({STATE_SIZE},), got {s.shape}")
        if not np.isfinite(s).all():
            raise ValueError("state must be finite")
        target = None if target is None else _vector3(target, "target")
        checkpoints = None if checkpoints is None else _points(checkpoints, "checkpoints")
        if current_checkpoint is not None:
            if checkpoints is None:
                raise ValueError("current_checkpoint needs checkpoints")
            index = current_checkpoint
            if isinstance(index, bool) or not isinstance(index, (int, np.integer)):
                raise ValueError(f"current_checkpoint must be an integer, got {current_checkpoint!r}")
            if not 0 <= current_checkpoint <= len(checkpoints):
                raise ValueError(
                    f"current_checkpoint must lie in 0..{len(checkpoints)}, got {current_checkpoint}"
                )
        trail = None if trail is None else _points(trail, "trail")
        wind = None if wind is None else _vector3(wind, "wind")
        with np.errstate(all="ignore"):  # far-away geometry overflows harmlessly and is clipped
            return self._draw(s, target, checkpoints, current_checkpoint, trail, wind)

    def _draw(self, s, target, checkpoints, current_checkpoint, trail, wind):
        centre, extent = self._view(target, checkpoints)
        img = self._background(centre, extent).copy()
        rect, thick = self._rect, self._thick
        short = min(self.width, self.height)

        def proj(p):
            return self._project(p, centre, extent)

        pos = s[POS]
        R_IB = rotation_matrix(s[ETA])
        arm = self.arm_length * self.vehicle_scale
        rotors = pos + arm * (np.asarray(ROTOR_POSITIONS_B) @ R_IB.T)  # (4, 3)
        fz = self._floor_z(centre, extent)

        def on_floor(p):
            p = np.array(p, dtype=np.float64)
            p[..., 2] = fz
            return p

        # Course, checkpoint floor marks, trail.
        cp_colors = None
        if checkpoints is not None and len(checkpoints) > 0:
            _draw_polyline(img, proj(checkpoints), COLORS["course"], rect, 1)
            _draw_discs(img, proj(on_floor(checkpoints)), COLORS["shadow"], rect, max(1.5, short / 240))
            cp_colors = np.tile(np.array(COLORS["checkpoint"], dtype=np.uint8), (len(checkpoints), 1))
            if current_checkpoint is not None:
                cp_colors[:current_checkpoint] = COLORS["checkpoint_reached"]
        if trail is not None:
            _draw_polyline(img, proj(trail), COLORS["trail"], rect, 2)

        # Shadow and drop line.
        _draw_lines(
            img,
            proj(on_floor(rotors[[0, 1]])),
            proj(on_floor(rotors[[2, 3]])),
            COLORS["shadow"],
            rect,
            thick,
        )
        _draw_lines(img, proj(pos), proj(on_floor(pos)), COLORS["drop_line"], rect, 1)

        # Markers.
        r_marker = max(3.0, short / 60)
        if cp_colors is not None:
            _draw_discs(img, proj(checkpoints), cp_colors, rect, r_marker * 1.5, r_marker * 1.5 - 2)
            if current_checkpoint is not None and current_checkpoint < len(checkpoints):
                c, gold = proj(checkpoints[current_checkpoint]), COLORS["checkpoint_current"]
                _draw_discs(img, c, gold, rect, r_marker * 1.8, r_marker * 1.8 - 3)
                _draw_discs(img, c, gold, rect, r_marker * 0.7)
        if target is not None:
            t_px = proj(target)
            _draw_discs(img, t_px, COLORS["target"], rect, r_marker)
            _draw_discs(img, t_px, COLORS["target"], rect, r_marker * 1.8, r_marker * 1.8 - 1.5)

        # Vehicle: each arm with its rotor disc, far to near.
        ring = np.linspace(0.0, 2 * np.pi, 17)
        rotor_radius = 0.4 * arm
        ring_B = rotor_radius * np.stack([np.cos(ring), np.sin(ring), np.zeros_like(ring)], axis=1)
        ring_I = ring_B @ R_IB.T  # (17, 3): a rotor disc's rim about its centre
        pos_px = proj(pos)
        for i in np.argsort(self._depth(rotors), kind="stable"):
            front = i == 0
            _draw_lines(img, pos_px, proj(rotors[i]), COLORS["front" if front else "arm"], rect, thick)
            _draw_polyline(img, proj(rotors[i] + ring_I), COLORS["front" if front else "rotor"], rect, 2)
        _draw_discs(img, pos_px, COLORS["hub"], rect, max(2.0, short / 120))

        if wind is not None and np.any(wind != 0):
            self._draw_arrow(img, pos_px, proj(pos + WIND_SCALE * wind), COLORS["wind"], rect, 2)

        if self._inset is not None:
            self._draw_inset(
                img,
                centre,
                extent,
                pos,
                rotors,
                target,
                checkpoints,
                cp_colors,
                current_checkpoint,
                trail,
            )
        return img

    @staticmethod
    def _draw_arrow(img, a, b, color, rect, thickness):
        a, b = np.asarray(a, dtype=np.float64), np.asarray(b, dtype=np.float64)
        d = b - a
        length = float(np.hypot(*d))
        _draw_lines(img, a, b, color, rect, thickness)
        if not math.isfinite(length) or length < 1.0:
            return
        head = min(10.0, 0.35 * length)
        u = d / length
        n = np.array([-u[1], u[0]])
        _draw_lines(
            img,
            np.stack([b, b]),
            np.stack([b - head * u + 0.5 * head * n, b - head * u - 0.5 * head * n]),
            color,
            rect,
            thickness,
        )

    def _draw_inset(
        self, img, centre, extent, pos, rotors, target, checkpoints, cp_colors, current, trail
    ):
        rect = self._inset
        x0, y0, x1, y1 = rect
        img[y0 + 1 : y1, x0 + 1 : x1] = self._base[y0 + 1 : y1, x0 + 1 : x1]
        inner = (x0 + 1, y0 + 1, x1 - 1, y1 - 1)
        r_mark = max(1.0, (x1 - x0) / 54)  # marker radius [px], 2.5 in a 480-px frame

        def top(p):
            return self._project_top(p, centre, extent)

        if checkpoints is not None and len(checkpoints) > 0:
            c_px = top(checkpoints)
            _draw_polyline(img, c_px, COLORS["course"], inner, 1)
            _draw_discs(img, c_px, cp_colors, inner, r_mark, r_mark - 1.5)
            if current is not None and current < len(checkpoints):
                _draw_discs(img, c_px[current], COLORS["checkpoint_current"], inner, r_mark)
        if trail is not None:
            _draw_polyline(img, top(trail), COLORS["trail"], inner, 1)
        if target is not None:
            _draw_discs(img, top(target), COLORS["target"], inner, r_mark)
        pos_px, r_px = top(pos), top(rotors)
        order = [1, 2, 3, 0]  # front arm last, on top
        for i in order:
            color = COLORS["front" if i == 0 else "arm"]
            _draw_lines(img, pos_px, r_px[i], color, inner, 2)
        colors = [COLORS["front" if i == 0 else "rotor"] for i in order]
        _draw_discs(img, r_px[order], colors, inner, 0.8 * r_mark)
