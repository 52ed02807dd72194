"""The viser viewer in a real browser: headless Chromium (Debian's ``chromium`` package, driven by
the ``playwright`` package with ``executable_path``; no browser is downloaded) loads the viewer
from an ephemeral localhost port. From the screenshots' pixels, against a screenshot of the empty
scene: the vessel tint and the rod's two colours lie where the initial camera projects the vessel
and the rod, and pressing the "Insert" button *in the browser* (a real click) reaches the
controls the scene polls, after which the advanced rod shows at its new place; and a mouse drag
on the magnet's gizmo reports the magnet's new pose.

Skipped, with the reason printed, only where no ``chromium`` executable can be found (``.ci/run``
installs it when missing)."""

from __future__ import annotations

import shutil
import sys
import time

import numpy as np
import pytest

from _viewer_scene import LUMEN_RADIUS, along, bent_centerline, bent_tube, place_rod, project, rod_model
from warp_rods.viewer import ViewerViser

WIDTH, HEIGHT = 1280, 800
PANEL_X = WIDTH - 350  # the GUI panel covers the right of the page


def classify(img: np.ndarray, empty: np.ndarray | None = None) -> dict[str, np.ndarray]:
    """Masks of the colours the viewer draws with (after shading and blending with the vessel),
    counting only pixels that differ from the ``empty`` scene's (grid, axes, base frame) when given."""
    r, g, b = (img[..., k].astype(int) for k in range(3))
    changed = np.ones(img.shape[:2], bool) if empty is None else np.abs(img.astype(int) - empty).max(-1) > 30
    return {name: m & changed for name, m in {
        "rod": (b - r > 20) & (b - g > 10) & (g - r > -15) & (b < 230),  # steel blue (not the purple trail)
        "magnetic": (r - b > 70) & (g - b > 25) & (r > 150),  # orange
        "vessel": (r - g > 18) & (r - b > 18) & ~((r - b > 70) & (g - b > 25)),  # pink, not orange
    }.items()}


def near(mask: np.ndarray, pixels: np.ndarray, radius: float) -> np.ndarray:
    """For each pixel position, whether ``mask`` has a pixel within ``radius``."""
    out = np.zeros(len(pixels), bool)
    rr = int(np.ceil(radius))
    for i, (x, y) in enumerate(np.round(pixels).astype(int)):
        if rr <= x < WIDTH - rr and rr <= y < HEIGHT - rr:
            out[i] = mask[y - rr : y + rr + 1, x - rr : x + rr + 1].any()
    return out


def band(pixels: np.ndarray, radius: float) -> np.ndarray:
    """Image mask of all pixels within ``radius`` of the polyline through ``pixels``."""
    yy, xx = np.mgrid[0:HEIGHT, 0:WIDTH]
    mask = np.zeros((HEIGHT, WIDTH), bool)
    for (x0, y0), (x1, y1) in zip(pixels[:-1], pixels[1:]):
        lo_x, hi_x = int(min(x0, x1) - radius - 1), int(max(x0, x1) + radius + 2)
        lo_y, hi_y = int(min(y0, y1) - radius - 1), int(max(y0, y1) + radius + 2)
        sx, sy = slice(max(lo_y, 0), max(min(hi_y, HEIGHT), 0)), slice(max(lo_x, 0), max(min(hi_x, WIDTH), 0))
        px, py = xx[sx, sy] - x0, yy[sx, sy] - y0
        dx, dy = x1 - x0, y1 - y0
        u = np.clip((px * dx + py * dy) / max(dx * dx + dy * dy, 1e-12), 0.0, 1.0)
        mask[sx, sy] |= (px - u * dx) ** 2 + (py - u * dy) ** 2 <= radius**2
    return mask


def chromium_or_skip() -> str:
    """Debian's chromium executable, or skip the test saying why."""
    chromium = shutil.which("chromium")
    if chromium is None:
        reason = "chromium not found on PATH (install Debian's package: apt-get install -y chromium)"
        print(f"SKIPPED: {reason}", file=sys.stderr)
        pytest.skip(reason)
    return chromium


def open_viewer(p, chromium: str, url: str):
    """(browser, page): headless Chromium (software WebGL) showing the viewer at ``url``, its
    websocket connected and the "software WebGL" notice closed."""
    browser = p.chromium.launch(executable_path=chromium, headless=True,
                                args=["--no-sandbox", "--disable-gpu", "--enable-unsafe-swiftshader"])
    page = browser.new_page(viewport={"width": WIDTH, "height": HEIGHT})
    page.goto(url)
    page.get_by_text("Connected").wait_for(timeout=20000)  # the websocket is up
    close = page.locator(".mantine-Notification-closeButton")
    if close.count():
        close.first.click()
    return browser, page


def screenshot(page) -> np.ndarray:
    import io

    from PIL import Image

    return np.asarray(Image.open(io.BytesIO(page.screenshot())).convert("RGB"))


def settled(page, count, timeout=90.0) -> np.ndarray:
    """Screenshots until ``count(img)`` stops changing (the scene arrived over the websocket and
    is drawn): two consecutive counts within 2 %, at least 0.5 s apart. The first frame with a
    shaded mesh can take 5-30 s: software WebGL compiles the shaders, slower on a loaded machine."""
    t0, last = time.perf_counter(), None
    while True:
        page.wait_for_timeout(500)
        img = screenshot(page)
        c = count(img)
        if last is not None and abs(c - last) <= 0.02 * max(c, last) + 5:
            print(f"settled after {time.perf_counter() - t0:.1f} s: {c}", file=sys.stderr)
            return img
        if time.perf_counter() - t0 > timeout:
            raise AssertionError(f"the picture did not settle in {timeout} s (last counts {last}, {c})")
        last = c


def test_viewer_draws_the_vessel_and_rod_in_chromium_and_insert_moves_it(tmp_path):
    chromium = chromium_or_skip()
    from playwright.sync_api import sync_playwright

    center = bent_centerline()
    vertices, faces, caps = bent_tube(center, LUMEN_RADIUS)
    model, pos = rod_model(center)
    state = model.state()
    place_rod(model, state, pos)
    viewer = ViewerViser(model, port=0, scale=1e3, thickness=3.0)
    try:
        walls = ~caps
        viewer.frame(np.array([vertices.min(0), vertices.max(0)]), points=vertices[np.unique(faces[walls])])
        controls = viewer.add_controls(increment_mm=1.0, motion="pause")
        with sync_playwright() as p:
            browser, page = open_viewer(p, chromium, viewer.url)

            empty = settled(page, lambda img: int((img[:, :PANEL_X] < 250).sum()))

            def colored(img):
                return int(sum(m[:, :PANEL_X].sum() for m in classify(img, empty).values()))

            viewer.set_vessel(vertices, faces, cap_faces=caps, frame=False)
            viewer.update(state)
            drawn = settled(page, colored)

            # Pressing Insert in the browser: the scene (here: the test) sees it and advances the rod.
            page.get_by_role("button", name="Insert").click()
            deadline = time.perf_counter() + 10.0
            while not controls.insert_requested and time.perf_counter() < deadline:
                time.sleep(0.05)
            assert controls.insert_requested, "the browser click did not reach the controls"
            advance = 25 * controls.increment_m  # 25 increments of 1 mm
            for k in range(1, 26):
                place_rod(model, state, along(center, np.linspace(0.0, 50e-3, 51) + k * controls.increment_m))
                viewer.update(state)
            moved = settled(page, colored)
            browser.close()
        from PIL import Image

        for name, img in (("empty", empty), ("drawn", drawn), ("inserted", moved)):
            Image.fromarray(img).save(tmp_path / f"{name}.png")
    finally:
        viewer.close()

    m_drawn, m_moved = classify(drawn, empty), classify(moved, empty)
    left = np.zeros((HEIGHT, WIDTH), bool)
    left[:, :PANEL_X] = True

    # Vessel: its tint fills the projected lumen (half-width LUMEN_RADIUS), and nothing outside.
    cpx, ppu = project(viewer, center, WIDTH, HEIGHT)
    lumen_px = float(np.min(ppu)) * LUMEN_RADIUS * viewer.scale
    inside = band(cpx, lumen_px + 3.0) & left
    vessel = m_drawn["vessel"] | m_drawn["rod"] | m_drawn["magnetic"]
    assert vessel[inside].mean() > 0.6, f"only {vessel[inside].mean():.0%} of the projected vessel is tinted"
    assert classify(empty)["vessel"][inside].mean() < 0.05, "the empty scene is already tinted where the vessel goes"
    outside = vessel & left & ~band(cpx, lumen_px + 12.0)
    assert outside.sum() < 0.02 * vessel[left].sum(), f"{outside.sum()} tinted pixels outside the vessel"

    # Rod: blue along the passive part, orange along the magnetised tip, where projected.
    def check_rod(mask, rod_pos, msg):
        rpx, _ = project(viewer, rod_pos, WIDTH, HEIGHT)
        passive, tip = rpx[:-8], rpx[-9:]
        on_screen = lambda q: q[(q[:, 0] > 5) & (q[:, 0] < PANEL_X - 5) & (q[:, 1] > 5) & (q[:, 1] < HEIGHT - 5)]
        hit_p = near(mask["rod"], on_screen(passive), 4.0)
        hit_m = near(mask["magnetic"], on_screen(tip), 4.0)
        assert hit_p.mean() > 0.9, f"{msg}: rod colour at {hit_p.mean():.0%} of the passive nodes"
        assert hit_m.mean() > 0.9, f"{msg}: orange at {hit_m.mean():.0%} of the magnetised nodes"
        return band(tip, 6.0)

    tip_before = check_rod(m_drawn, pos, "drawn")
    tip_after = check_rod(m_moved, along(center, np.linspace(0.0, 50e-3, 51) + advance), "after insert")
    # The tip left its old place: orange there dropped (where the two tip bands do not overlap).
    only_before = tip_before & ~tip_after & left
    assert m_moved["magnetic"][only_before].sum() < 0.2 * max(m_drawn["magnetic"][only_before].sum(), 1), \
        "the orange tip is still drawn where it was before the insertion"
    assert m_drawn["magnetic"][only_before].sum() > 30


def test_dragging_the_magnet_gizmo_in_chromium_reports_the_pose(tmp_path):
    """A real mouse drag on the gizmo's translation arrow (found by projecting the gizmo's local x
    axis with the initial camera) reaches ``controls.magnet_position`` and the ``on_magnet_pose``
    callback; the scene then moves the field, and the gizmo follows."""
    chromium = chromium_or_skip()
    from playwright.sync_api import sync_playwright

    from warp_rods.fields import Cylinder, MagnetField

    center = bent_centerline()
    vertices, faces, caps = bent_tube(center, LUMEN_RADIUS)
    model, pos = rod_model(center)
    state = model.state()
    place_rod(model, state, pos)
    start = np.array([0.0, 0.0, 0.05])  # m, 50 mm above the vessel's plane
    field = MagnetField(Cylinder(diameter=0.02, height=0.02), position=start, axis=[0.0, 0.0, -1.0],
                        bounds=((-0.06, 0.06), (-0.06, 0.06), (0.04, 0.1)), spacing=0.01)
    control = model.control(field)
    viewer = ViewerViser(model, port=0, scale=1e3)
    poses = []
    try:
        viewer.set_vessel(vertices, faces, cap_faces=caps)
        controls = viewer.add_controls(source="magnet", auto_steer=False)
        controls.on_magnet_pose(lambda p, r: poses.append((p, r)))
        viewer.update(state, control)  # creates the magnet and its gizmo
        gizmo_scale_m = viewer.handles["magnet"].scale / viewer.scale
        grab = start + field.rotation[0] @ np.array([0.7 * gizmo_scale_m, 0.0, 0.0])  # on the local-x arrow
        (x, y), = project(viewer, grab[None], WIDTH, HEIGHT)[0]
        with sync_playwright() as p:
            browser, page = open_viewer(p, chromium, viewer.url)
            settled(page, lambda img: int((img[:, :PANEL_X] < 250).sum()))
            page.mouse.move(x, y)
            page.mouse.down()
            for i in range(1, 11):
                page.mouse.move(x + 8 * i, y, steps=2)
                page.wait_for_timeout(50)
            page.mouse.up()
            deadline = time.perf_counter() + 10.0
            while controls.magnet_position is None and time.perf_counter() < deadline:
                time.sleep(0.05)
            page.screenshot(path=str(tmp_path / "dragged.png"))
            browser.close()
        assert controls.magnet_position is not None, "the drag did not reach the controls"
        moved = controls.magnet_position - start
        assert np.linalg.norm(moved) > 1e-3, f"the magnet moved only {moved} m"
        np.testing.assert_allclose(controls.magnet_rotation @ controls.magnet_rotation.T, np.eye(3), atol=1e-6)
        assert poses and np.array_equal(poses[-1][0], controls.magnet_position)
        field.set(position=controls.magnet_position)  # the scene applies it
        viewer.update(state, control)
        np.testing.assert_allclose(viewer.handles["magnet"].position, controls.magnet_position * 1e3, atol=1e-6)
    finally:
        viewer.close()


def test_clicking_the_vessel_in_chromium_picks_the_target_there(tmp_path):
    """With "Pick the target by a click" checked in the browser, a real mouse click on the vessel
    (at the projected pixel of a point of its centerline, the bend's middle) reaches the controls as
    the camera's ray (viser's click event, display units → metres); the target it selects
    (``warp_rods.vessels.pick.target_on_ray``) lies inside the vessel within a lumen radius of the
    clicked centerline point. Would catch a ray left in display units, a click that never arrives,
    or a pick that lands on the wall or in the background."""
    chromium = chromium_or_skip()
    from playwright.sync_api import sync_playwright

    from warp_rods.vessels import Lumen
    from warp_rods.vessels.pick import target_on_ray

    center = bent_centerline()
    vertices, faces, caps = bent_tube(center, LUMEN_RADIUS)
    model, pos = rod_model(center)
    state = model.state()
    place_rod(model, state, pos)
    viewer = ViewerViser(model, port=0, scale=1e3)
    try:
        viewer.frame(np.array([vertices.min(0), vertices.max(0)]), points=vertices[np.unique(faces[~caps])])
        viewer.set_vessel(vertices, faces, cap_faces=caps, frame=False)
        viewer.update(state)
        controls = viewer.add_controls(motion="pause")
        aim = center[len(center) // 2]
        (x, y), = project(viewer, aim[None], WIDTH, HEIGHT)[0]
        assert 0 < x < PANEL_X and 0 < y < HEIGHT
        with sync_playwright() as p:
            browser, page = open_viewer(p, chromium, viewer.url)
            settled(page, lambda img: int((img[:, :PANEL_X] < 250).sum()))
            page.get_by_text("Pick the target by a click").click()
            deadline = time.perf_counter() + 10.0
            while not controls.pick_armed and time.perf_counter() < deadline:
                time.sleep(0.05)
            assert controls.pick_armed, "the checkbox did not reach the controls"
            page.mouse.click(x, y)
            deadline = time.perf_counter() + 10.0
            ray = None
            while ray is None and time.perf_counter() < deadline:
                ray = controls.take_pick()
                time.sleep(0.05)
            page.screenshot(path=str(tmp_path / "picked.png"))
            browser.close()
        assert ray is not None, "the click did not reach the controls"
        assert not controls.pick_armed  # one click, one pick
        lumen = Lumen.from_arrays(vertices, faces, cap_faces=caps)
        target = target_on_ray(lumen, *ray, min_clearance=0.3e-3)
        assert np.linalg.norm(target - aim) < LUMEN_RADIUS, (target, aim)
        assert float(lumen.query(target[None]).clearance[0]) > 0.5 * LUMEN_RADIUS
    finally:
        viewer.close()
