"""The software renderer: frame contract, camera geometry, attitude, clipping, markers, errors."""

from __future__ import annotations

import math

import numpy as np
import pytest

from quadenv.envs.render import COLORS, Renderer
from quadenv.sim.dynamics import hover_state

VEHICLE = ("arm", "front", "rotor", "hub")
COURSE = np.array([[0.0, 0.0, 1.0], [1.5, 0.0, 1.0], [1.5, 1.5, 1.5], [0.0, 1.5, 1.0]])


def color_mask(img, names, exclude=None):
    """Pixels drawn in any of the named colours, optionally outside a rectangle (u0, v0, u1, v1)."""
    mask = np.zeros(img.shape[:2], dtype=bool)
    for name in names:
        mask |= (img == np.array(COLORS[name], dtype=np.uint8)).all(axis=-1)
    if exclude is not None:
        u0, v0, u1, v1 = exclude
        mask[v0 : v1 + 1, u0 : u1 + 1] = False
    return mask


def only_inside(mask, rect):
    u0, v0, u1, v1 = rect
    out = np.zeros_like(mask)
    out[v0 : v1 + 1, u0 : u1 + 1] = mask[v0 : v1 + 1, u0 : u1 + 1]
    return out


def centroid(mask):
    """(u, v) centroid of a pixel mask."""
    v, u = np.nonzero(mask)
    assert len(u) > 0, "no pixels of the wanted colour"
    return np.array([u.mean(), v.mean()])


def unit(v):
    return np.asarray(v, dtype=float) / np.linalg.norm(v)


@pytest.mark.parametrize("size", [(480, 480), (640, 360), (200, 300), (96, 64), (32, 32)])
def test_frame_shape_and_dtype(size):
    width, height = size
    r = Renderer(width, height)
    img = r.draw(hover_state((0.2, 0.1, 1.0)), target=(0, 0, 1), checkpoints=COURSE, trail=COURSE)
    assert img.shape == (height, width, 3)
    assert img.dtype == np.uint8
    # Something beside the background was drawn.
    assert (~color_mask(img, ["background"])).any()


def test_colours_are_distinct():
    values = list(COLORS.values())
    assert len(set(values)) == len(values)
    assert all(len(c) == 3 and all(0 <= x <= 255 for x in c) for c in values)


def test_same_input_same_image_and_frames_are_independent_copies():
    kwargs = dict(
        target=(0, 0, 1), checkpoints=COURSE, current_checkpoint=1, trail=COURSE, wind=(0.3, 0, 0)
    )
    s = hover_state((0.3, -0.2, 1.1), yaw=0.4)
    a = Renderer().draw(s, **kwargs)
    r = Renderer()
    b = r.draw(s, **kwargs)
    b_copy = b.copy()
    r.draw(hover_state((1.0, 1.0, 0.5)), target=(0, 0, 1))  # a different frame in between
    c = r.draw(s, **kwargs)
    np.testing.assert_array_equal(a, b)
    np.testing.assert_array_equal(b, c)
    np.testing.assert_array_equal(b, b_copy)  # an earlier frame is not drawn over by later ones


def test_camera_axes_z_up_x_right():
    r = Renderer()
    o = r.project(np.zeros(3))
    du_x = (r.project([1.0, 0, 0]) - o)[0]
    du_z, dv_z = r.project([0, 0, 1.0]) - o
    assert du_x > 0  # +x to the right
    assert abs(du_z) < 1e-9 and dv_z < 0  # +z straight up the screen (rows grow downwards)
    # The view centre is the image centre.
    course_centre = (COURSE.min(axis=0) + COURSE.max(axis=0)) / 2
    np.testing.assert_allclose(r.project(course_centre, checkpoints=COURSE), [240, 240])


def test_view_extent_scales_the_projection():
    near, far = Renderer(view_extent=1.0), Renderer(view_extent=4.0)
    p, q = np.zeros(3), np.array([0.3, -0.2, 0.5])
    d_near = np.linalg.norm(near.project(q) - near.project(p))
    d_far = np.linalg.norm(far.project(q) - far.project(p))
    assert d_near / d_far == pytest.approx(4.0)
    # At the largest extent the corners of the viewed cube stay inside the image.
    r = Renderer(300, 200, view_extent=2.0)
    corners = np.array([[x, y, z] for x in (-2, 2) for y in (-2, 2) for z in (-2, 2)], dtype=float)
    px = r.project(corners)
    assert (px >= 0).all() and (px[:, 0] <= 299).all() and (px[:, 1] <= 199).all()


@pytest.mark.parametrize("direction", [(0.5, 0, 0), (0, 0.5, 0), (0, 0, 0.5), (-0.4, 0.3, -0.2)])
def test_moving_the_vehicle_shifts_its_pixels_as_the_projection_says(direction):
    r = Renderer()
    target = np.array([0.0, 0.0, 1.0])
    p = np.array([0.1, -0.2, 1.0])
    q = p + np.array(direction)
    img_p = r.draw(hover_state(p, yaw=0.3), target=target)
    img_q = r.draw(hover_state(q, yaw=0.3), target=target)
    assert not np.array_equal(img_p, img_q)
    shift = centroid(color_mask(img_q, VEHICLE, r.inset_rect)) - centroid(
        color_mask(img_p, VEHICLE, r.inset_rect)
    )
    expected = r.project(q, target=target) - r.project(p, target=target)
    assert np.linalg.norm(expected) > 10  # a real move on screen
    np.testing.assert_allclose(shift, expected, atol=2.0)


def front_direction(r, img, pos, target, top):
    """Unit screen direction from the vehicle's centre to the centroid of its front-arm pixels."""
    if top:
        mask = only_inside(color_mask(img, ["front"]), r.inset_rect)
        centre = r.project_top(pos, target=target)
    else:
        mask = color_mask(img, ["front"], r.inset_rect)
        centre = r.project(pos, target=target)
    return unit(centroid(mask) - centre)


@pytest.mark.parametrize("yaw_deg", [0.0, 90.0, 180.0, -90.0])
def test_yaw_turns_the_front_arm(yaw_deg):
    """Z-Y-X Euler angles: a yaw psi turns body +x (rotor 1) to (cos psi, sin psi, 0)."""
    r = Renderer()
    target = np.array([0.0, 0.0, 1.0])
    pos = np.array([0.2, 0.1, 1.0])
    img = r.draw(hover_state(pos, yaw=math.radians(yaw_deg)), target=target)
    heading = np.array([math.cos(math.radians(yaw_deg)), math.sin(math.radians(yaw_deg)), 0.0])
    # Plan view: inertial x right, y up (the image's rows grow downwards).
    top = front_direction(r, img, pos, target, top=True)
    np.testing.assert_allclose(top, [heading[0], -heading[1]], atol=0.1)
    # Oblique view: along the projection of the heading.
    main = front_direction(r, img, pos, target, top=False)
    expected = unit(r.project(pos + heading, target=target) - r.project(pos, target=target))
    assert main @ expected > 0.98


def test_yaw_of_90_degrees_changes_the_image():
    r = Renderer()
    a = r.draw(hover_state((0, 0, 1)), target=(0, 0, 1))
    b = r.draw(hover_state((0, 0, 1), yaw=math.pi / 2), target=(0, 0, 1))
    assert not np.array_equal(a, b)


def test_positive_pitch_lowers_the_nose():
    """R_y(theta) maps body +x to (cos theta, 0, -sin theta): a positive pitch puts rotor 1 lower."""
    r = Renderer(inset=False)
    target = np.zeros(3)
    level = hover_state((0, 0, 0))
    pitched = level.copy()
    pitched[4] = 0.5
    v_level = centroid(color_mask(r.draw(level, target=target), ["front"]))[1]
    v_pitched = centroid(color_mask(r.draw(pitched, target=target), ["front"]))[1]
    assert v_pitched > v_level + 5  # rows grow downwards


def test_shadow_and_drop_line_sit_below_the_vehicle():
    r = Renderer(inset=False)
    target = np.array([0.0, 0.0, 1.0])
    pos = np.array([0.3, 0.2, 1.5])
    img = r.draw(hover_state(pos), target=target)
    ground = np.array([pos[0], pos[1], 0.0])  # z = 0 lies in the viewed cube
    np.testing.assert_allclose(centroid(color_mask(img, ["shadow"])), r.project(ground, target=target),
                               atol=1.5)  # fmt: skip
    higher = r.draw(hover_state(pos + np.array([0, 0, 0.5])), target=target)
    assert color_mask(higher, ["drop_line"]).sum() > color_mask(img, ["drop_line"]).sum()


def test_markers_draw_their_colours_only_when_given():
    r = Renderer()
    s = hover_state((0.5, 0.5, 1.0))
    bare = r.draw(s)
    marker_colours = [
        "target", "course", "checkpoint", "checkpoint_current", "checkpoint_reached", "trail", "wind",
    ]  # fmt: skip
    for name in marker_colours:
        assert not color_mask(bare, [name]).any(), name

    trail = np.c_[np.linspace(-1, 0.5, 50), np.linspace(1, 0.5, 50), np.ones(50)]
    img = r.draw(s, checkpoints=COURSE, current_checkpoint=2, trail=trail, wind=(0.5, 0, 0))
    for name in ["course", "checkpoint", "checkpoint_current", "checkpoint_reached", "trail", "wind"]:
        assert color_mask(img, [name]).any(), name
    assert not color_mask(img, ["target"]).any()
    # The highlight is on the current checkpoint.
    gold = color_mask(img, ["checkpoint_current"], r.inset_rect)
    np.testing.assert_allclose(centroid(gold), r.project(COURSE[2], checkpoints=COURSE), atol=1.0)

    done = r.draw(s, checkpoints=COURSE, current_checkpoint=len(COURSE))
    assert color_mask(done, ["checkpoint_reached"]).any()
    assert not color_mask(done, ["checkpoint_current"]).any()
    assert not color_mask(done, ["checkpoint"]).any()

    with_target = r.draw(s, target=(0.0, 0.0, 1.0))
    mask = color_mask(with_target, ["target"], r.inset_rect)
    np.testing.assert_allclose(centroid(mask), r.project([0, 0, 1.0], target=(0, 0, 1.0)), atol=1.0)


@pytest.mark.parametrize(
    "position", [(50.0, 0.0, 1.0), (1e6, -1e6, 1e6), (-1e300, 1e300, 1e300), (0.0, 0.0, -30.0)]
)
def test_far_out_of_view_draws_nothing_and_does_not_raise(position):
    r = Renderer()
    s = hover_state(position, yaw=1.0)
    s[3:5] = (0.3, -0.2)
    img = r.draw(s, target=(0, 0, 1), trail=np.array([position, position]), wind=(1.0, 2.0, 0.0))
    assert not color_mask(img, [*VEHICLE, "trail", "wind"], r.inset_rect).any()
    assert color_mask(img, ["target"]).any()
    if abs(position[0]) > 10:  # out of the plan view too
        assert not color_mask(img, [*VEHICLE, "trail", "wind"]).any()


def test_segments_crossing_the_image_from_far_away_are_clipped_not_dropped():
    r = Renderer()
    trail = np.array([[-1e6, 0.0, 1.0], [1e6, 0.0, 1.0]])  # passes through the view centre
    img = r.draw(hover_state((0, 3.0, 1.0)), target=(0, 0, 1), trail=trail)
    mask = color_mask(img, ["trail"], r.inset_rect)
    assert mask.sum() > 200  # a line across the whole frame
    # Every trail pixel lies on the projected line (within the 2-px thickness).
    a, b = r.project([[-1.0, 0, 1], [1.0, 0, 1]], target=(0, 0, 1))
    d = unit(b - a)
    v, u = np.nonzero(mask)
    offsets = np.c_[u, v] - a
    assert np.abs(offsets[:, 0] * d[1] - offsets[:, 1] * d[0]).max() < 2.0


def test_partly_visible_vehicle_is_clipped():
    r = Renderer(inset=False)
    # Put the vehicle's centre 10 px left of the image: its arms reach into it.
    u0, u1 = r.project([0.0, 0, 0])[0], r.project([1.0, 0, 0])[0]
    x = (-10.0 - u0) / (u1 - u0)
    img = r.draw(hover_state((x, 0, 0)))
    assert color_mask(img, VEHICLE).any()
    assert not color_mask(img, ["hub"]).any()  # the hub, 10 px out, stays out


def test_no_inset():
    r = Renderer(inset=False)
    assert r.inset_rect is None
    with pytest.raises(ValueError, match="inset"):
        r.project_top(np.zeros(3))
    small = Renderer(64, 64)
    assert small.inset_rect is None  # too small for one


@pytest.mark.parametrize(
    ("kwargs", "name"),
    [
        (dict(state=np.zeros(11)), "state"),
        (dict(state=np.full(12, np.nan)), "state"),
        (dict(target=(0.0, 1.0)), "target"),
        (dict(target=(0.0, np.inf, 1.0)), "target"),
        (dict(checkpoints=np.zeros(3)), "checkpoints"),
        (dict(checkpoints=np.zeros((4, 2))), "checkpoints"),
        (dict(trail=np.zeros((5, 4))), "trail"),
        (dict(wind=np.zeros(2)), "wind"),
        (dict(current_checkpoint=0), "current_checkpoint"),
        (dict(checkpoints=COURSE, current_checkpoint=5), "current_checkpoint"),
        (dict(checkpoints=COURSE, current_checkpoint=-1), "current_checkpoint"),
        (dict(checkpoints=COURSE, current_checkpoint=1.5), "current_checkpoint"),
    ],
)
def test_bad_draw_arguments_raise_naming_the_argument(kwargs, name):
    kwargs = dict(kwargs)
    state = kwargs.pop("state", np.zeros(12))
    with pytest.raises(ValueError, match=name):
        Renderer(64, 64).draw(state, **kwargs)


@pytest.mark.parametrize(
    ("kwargs", "name"),
    [
        (dict(width=0), "width"),
        (dict(width=100.5), "width"),
        (dict(height=8), "height"),
        (dict(view_extent=-1.0), "view_extent"),
        (dict(view_extent=float("nan")), "view_extent"),
        (dict(vehicle_scale=0.0), "vehicle_scale"),
    ],
)
def test_bad_constructor_arguments_raise_naming_the_argument(kwargs, name):
    with pytest.raises(ValueError, match=name):
        Renderer(**kwargs)


def test_bad_project_points_raise():
    with pytest.raises(ValueError, match="points"):
        Renderer().project(np.zeros((4, 2)))
