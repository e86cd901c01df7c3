"""Pictures, videos and the live viewer of the MuJoCo workstation (forcetrace.render).

Pictures are drawn offscreen (EGL or OSMesa here); the picture tests skip, with the reason, on a
machine where no OpenGL backend can make a context. The viewer test needs Debian's xvfb and
skips without it.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pytest

from forcetrace.arm.kinematics import DEFAULT_GEOMETRY, inverse
from forcetrace.cli import main
from forcetrace.contour import ContourPoint
from forcetrace.errors import RenderError
from forcetrace.evaluation.metrics import probe_centre_path
from forcetrace.render import gl
from forcetrace.render.offscreen import parse_size
from forcetrace.render.picture import WorkstationCamera, pose_arm, save_picture
from forcetrace.render.scene import Overlay
from forcetrace.render.video import VideoRecorder
from forcetrace.shapes import load_shape
from processes import gl_problem

SRC = Path(__file__).resolve().parents[1] / "src"
Z_TRACE_M = 0.02  # tracing height of the probe centre above the table top [m]
SIZE = (240, 180)


needs_gl = pytest.mark.skipif(gl_problem() is not None, reason=f"no OpenGL: {gl_problem()}")


@pytest.fixture(scope="module")
def ws():
    from forcetrace.sim import Workstation

    with Workstation.from_profile("ideal", shape=load_shape("square")) as workstation:
        pose_arm(workstation, inverse(np.array([0.22, 0.0, 0.09]), workstation.nominal_geometry))
        yield workstation


def probe_path_m(ws, n: int | None = None) -> np.ndarray:
    """The true probe-centre path round the object at tracing height, shape (n, 3), [m]."""
    path = np.asarray(probe_centre_path(ws.shape.placed(ws.table_origin_m), ws.probe_radius_m).coords)
    if n is not None:
        path = path[np.linspace(0, len(path) - 1, n).astype(int)]
    return np.column_stack([path, np.full(len(path), Z_TRACE_M)])


def points_of(path_m: np.ndarray) -> list[ContourPoint]:
    return [ContourPoint(np.zeros(5), p, np.array([1.5, 0.0, 0.0]), 0.1 * i)
            for i, p in enumerate(path_m)]


def object_geoms(model) -> list[int]:
    import mujoco

    names = [mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_GEOM, i) for i in range(model.ngeom)]
    return [i for i, name in enumerate(names) if name and name.startswith("object_")]


def dilate(mask: np.ndarray, radius_px: int) -> np.ndarray:
    """Binary dilation by a square of side 2 radius + 1 (numpy only)."""
    out = mask.copy()
    padded = np.pad(mask, radius_px)
    h, w = mask.shape
    for dy in range(2 * radius_px + 1):
        for dx in range(2 * radius_px + 1):
            out |= padded[dy:dy + h, dx:dx + w]
    return out


# --- backend choice (no GL needed) ---------------------------------------------------------


def test_mujoco_gl_is_obeyed_and_checked():
    assert gl.choose_backend({"MUJOCO_GL": "osmesa", "DISPLAY": ":0"}) == "osmesa"
    with pytest.raises(RenderError, match="egl, osmesa, glfw"):
        gl.choose_backend({"MUJOCO_GL": "vulkan"})


def test_display_means_glfw_and_headless_means_egl_then_osmesa(monkeypatch):
    assert gl.choose_backend({"DISPLAY": ":1"}) == "glfw"
    monkeypatch.setattr(gl, "library_installed", lambda backend: True)
    assert gl.choose_backend({}) == "egl"
    monkeypatch.setattr(gl, "library_installed", lambda backend: backend == "osmesa")
    assert gl.choose_backend({}) == "osmesa"


def test_no_library_names_the_debian_packages(monkeypatch):
    monkeypatch.setattr(gl, "library_installed", lambda backend: False)
    with pytest.raises(RenderError) as error:
        gl.choose_backend({})
    assert "libegl1" in str(error.value) and "libosmesa6" in str(error.value)
    assert "\n" not in str(error.value)


def test_bad_sizes_and_file_types_are_refused(tmp_path):
    assert parse_size("320x200") == (320, 200)
    for text in ("320", "320x", "axb", "8x8", "99999x10"):
        with pytest.raises(RenderError):
            parse_size(text)
    with pytest.raises(RenderError, match=".png"):
        save_picture(np.zeros((4, 4, 3), np.uint8), tmp_path / "x.bmp")


def test_a_long_contour_is_thinned_to_the_segment_budget_keeping_both_ends():
    import mujoco

    from forcetrace.render.scene import CONTOUR_MAX_SEGMENTS, add_polyline

    model = mujoco.MjModel.from_xml_string("<mujoco><worldbody/></mujoco>")
    scene = mujoco.MjvScene(model, maxgeom=1000)
    t = np.linspace(0.0, 2.0 * np.pi, 999)
    ring = np.column_stack([0.3 + 0.03 * np.cos(t), 0.03 * np.sin(t), np.full_like(t, 0.02)])
    add_polyline(scene, ring)
    assert CONTOUR_MAX_SEGMENTS // 2 < scene.ngeom <= CONTOUR_MAX_SEGMENTS
    ends = [np.asarray(scene.geoms[i].pos) for i in (0, scene.ngeom - 1)]
    # a capsule sits at its segment's midpoint: the first is next to ring[0], the last to ring[-1]
    step_m = 2 * np.pi * 0.03 / CONTOUR_MAX_SEGMENTS
    assert np.linalg.norm(ends[0] - ring[0]) < step_m and np.linalg.norm(ends[1] - ring[-1]) < step_m


# --- pictures -------------------------------------------------------------------------------


@needs_gl
def test_overview_picture_is_not_blank(ws):
    with WorkstationCamera(ws, camera="overview", size=SIZE) as view:
        rgb = view.picture()
    assert rgb.shape == (SIZE[1], SIZE[0], 3) and rgb.dtype == np.uint8
    assert rgb.reshape(-1, 3).std(axis=0).mean() > 10.0  # grey levels vary, not one colour
    assert len(np.unique(rgb.reshape(-1, 3), axis=0)) > 100


@needs_gl
def test_contour_is_drawn_round_the_object_seen_from_above(ws):
    """The contour's pixels ring the object's pixels, within probe radius + capsule + 1 px."""
    with WorkstationCamera(ws, camera="top", size=SIZE, legend=False) as view:
        bare = view.picture()
        ids = view.geom_ids()
        drawn = view.picture(Overlay(contour_base_m=probe_path_m(ws)))
    obj = np.isin(ids, object_geoms(ws.model))
    changed = np.any(bare != drawn, axis=-1)
    assert obj.sum() > 200 and changed.sum() > 100
    ys, xs = np.nonzero(obj)
    px_per_m = (xs.max() - xs.min() + 1) / ws.shape.extent_m[0]  # +x is image left-right
    reach_px = int(np.ceil((ws.probe_radius_m + 0.0012) * px_per_m)) + 2
    assert np.mean(dilate(obj, reach_px)[changed]) > 0.98  # all near the object
    assert np.mean(obj[changed]) < 0.2  # ... and outside it (the probe centre path)
    cy, cx = np.nonzero(changed)
    assert abs(cx.mean() - xs.mean()) < 2.0 and abs(cy.mean() - ys.mean()) < 2.0
    assert cx.min() < xs.min() and cx.max() > xs.max() and cy.min() < ys.min() and cy.max() > ys.max()


@needs_gl
def test_force_arrow_is_green_and_points_along_the_force(ws):
    tip = probe_path_m(ws)[0]
    with WorkstationCamera(ws, camera="top", size=SIZE, legend=False) as view:
        bare = view.picture()
        push_x = view.picture(Overlay(force_at_m=tip, force_base_n=np.array([2.5, 0.0, 0.0])))
        push_y = view.picture(Overlay(force_at_m=tip, force_base_n=np.array([0.0, 2.5, 0.0])))
    for rgb, along in ((push_x, 0), (push_y, 1)):
        changed = np.any(bare != rgb, axis=-1)  # the arrow and its shadow
        r, g, b = np.moveaxis(rgb.astype(int), -1, 0)
        green = changed & (g > r + 40) & (g > b + 40)
        assert green.sum() > 20
        ys, xs = np.nonzero(green)
        extent = (xs.max() - xs.min(), ys.max() - ys.min())  # top view: +x right, +y up
        assert extent[along] > 2 * extent[1 - along]



@needs_gl
def test_top_view_has_x_to_the_right_and_y_up_as_the_plots(ws):
    """A dot 40 mm along +x of the table origin shows right of a dot at the origin, one 40 mm
    along +y above it (image rows grow downwards), each by more than 20 px at 240x180."""
    origin = np.array([*ws.table_origin_m[:2], 0.06])
    centres = {}
    with WorkstationCamera(ws, camera="top", size=SIZE, legend=False) as view:
        bare = view.picture()
        for name, offset in (("o", (0, 0)), ("x", (0.04, 0)), ("y", (0, 0.04))):
            dot = origin + np.array([*offset, 0.0])
            rgb = view.picture(Overlay(contour_base_m=dot[None, :]))
            ys, xs = np.nonzero(np.any(rgb != bare, axis=-1))
            centres[name] = (xs.mean(), ys.mean())
    assert centres["x"][0] > centres["o"][0] + 20 and abs(centres["x"][1] - centres["o"][1]) < 3
    assert centres["y"][1] < centres["o"][1] - 20 and abs(centres["y"][0] - centres["o"][0]) < 3


@needs_gl
@pytest.mark.parametrize("n_points, every, frames", [(7, 3, 4), (8, 3, 4), (5, 1, 6)])
def test_gif_has_one_frame_per_kth_point_and_a_closing_one(ws, tmp_path, n_points, every, frames):
    from PIL import Image

    path = tmp_path / "trace.gif"
    with VideoRecorder(ws, path, fps=10, size=(160, 120), camera="top", every=every) as video:
        for point in points_of(probe_path_m(ws, n_points)):
            video.on_point(point)
    with Image.open(path) as gif:
        assert gif.n_frames == frames == video.frames


@needs_gl
def test_mp4_has_the_expected_frames(ws, tmp_path):
    pytest.importorskip("imageio_ffmpeg", reason="MP4 needs imageio-ffmpeg")
    import imageio.v3 as iio

    path = tmp_path / "trace.mp4"
    with VideoRecorder(ws, path, fps=10, size=(160, 112), every=2) as video:
        for point in points_of(probe_path_m(ws, 9)):
            video.on_point(point)
    assert sum(1 for _ in iio.imiter(path, plugin="pyav" if _has("av") else None)) == 6


def _has(module: str) -> bool:
    try:
        __import__(module)
    except ImportError:
        return False
    return True


def test_unknown_video_type_is_refused(tmp_path):
    with pytest.raises(RenderError, match=".gif or .mp4"):
        VideoRecorder(object(), tmp_path / "trace.avi")


# --- the command ----------------------------------------------------------------------------


@needs_gl
def test_render_command_writes_a_picture_of_the_given_size(tmp_path, capsys):
    from PIL import Image

    out = tmp_path / "ws.png"
    assert main(["render", "--shape", "star", "-o", str(out), "--size", "200x150", "--camera", "top"]) == 0
    with Image.open(out) as picture:
        assert picture.size == (200, 150) and np.asarray(picture).std() > 10.0
    assert main(["render", "-o", str(out), "--camera", "nowhere"]) == 2
    assert "overview" in capsys.readouterr().err


@needs_gl
def test_render_of_a_stored_trace_draws_its_contour_and_poses_the_arm(ws, tmp_path):
    from PIL import Image

    from forcetrace.store import Library

    db, path = tmp_path / "lib.db", probe_path_m(ws, 40)
    with Library.open(db) as library:
        trace_id = library.begin_trace(
            shape="square", outline_table_m=ws.shape.vertices_m.tolist(),
            table_origin_m=tuple(ws.table_origin_m), probe_radius_m=ws.probe_radius_m,
            profile="ideal", algorithm="paper", parameters={"probe": None}, seed=0)
        for p in path:
            library.add_point(trace_id, ContourPoint(inverse(p, DEFAULT_GEOMETRY), p, np.array([2.0, 0, 0]), 0.0))
    shots = {}
    for name, extra in (("trace", ["--trace", str(trace_id), "--db", str(db)]), ("bare", ["--shape", "square"])):
        out = tmp_path / f"{name}.png"
        assert main(["render", *extra, "-o", str(out), "--camera", "top", "--size", "240x180"]) == 0
        shots[name] = np.asarray(Image.open(out))
    changed = np.any(shots["trace"] != shots["bare"], axis=-1)
    blue = shots["trace"][changed].astype(float)
    assert changed.sum() > 100 and np.mean(blue[:, 2] > blue[:, 0]) > 0.3  # the blue contour


# --- the live viewer --------------------------------------------------------------------------


def test_viewer_without_a_display_says_so_in_one_line(ws, monkeypatch):
    from forcetrace.render.viewer import LiveViewer

    monkeypatch.delenv("DISPLAY", raising=False)
    with pytest.raises(RenderError, match="needs a display") as error:
        LiveViewer(ws).__enter__()
    assert "\n" not in str(error.value)


VIEWER_SCRIPT = textwrap.dedent("""
    import numpy as np
    from forcetrace.contour import ContourPoint
    from forcetrace.render import LiveViewer
    from forcetrace.shapes import load_shape
    from forcetrace.sim import Workstation
    with Workstation.from_profile("ideal", shape=load_shape("square")) as ws:
        with LiveViewer(ws, every=2) as viewer:
            for k in range(9):
                viewer.on_point(ContourPoint(np.zeros(5), np.array([0.26, -0.04 + 0.01 * k, 0.02]),
                                             np.array([1.0, 0.0, 0.0]), 0.0))
            running, geoms = viewer.is_running, viewer._handle.user_scn.ngeom
        print(running, geoms, viewer.syncs)
""")


@pytest.fixture
def xvfb_env():
    """Environment for a subprocess on a fresh Xvfb display (skips without Debian's xvfb)."""
    if shutil.which("Xvfb") is None:
        pytest.skip("Debian's xvfb is not installed")
    display = f":{200 + os.getpid() % 500}"
    server = subprocess.Popen(["Xvfb", display, "-screen", "0", "640x480x24", "-nolisten", "tcp"],
                              stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    time.sleep(0.5)
    env = {**os.environ, "DISPLAY": display, "PYTHONPATH": str(SRC)}
    env.pop("MUJOCO_GL", None)
    yield env
    server.terminate()
    server.wait(timeout=10)


def test_live_viewer_shows_the_growing_contour_under_xvfb(xvfb_env):
    run = subprocess.run([sys.executable, "-c", VIEWER_SCRIPT], env=xvfb_env, capture_output=True,
                         text=True, timeout=60)
    assert run.returncode == 0, run.stderr[-2000:]
    running, geoms, syncs = run.stdout.split()
    # 9 points: 8 capsules + 1 arrow; synced on enter, at points 0, 2, 4, 6, 8 and on close
    assert (running, int(geoms), int(syncs)) == ("True", 9, 7)


def test_shell_view_without_a_display_is_a_one_line_error():
    env = {k: v for k, v in os.environ.items() if k != "DISPLAY"}
    env["PYTHONPATH"] = str(SRC)
    run = subprocess.run([sys.executable, "-m", "forcetrace.cli", "shell", "--view"], input="q\n",
                         env=env, capture_output=True, text=True, timeout=60)
    assert run.returncode == 2
    assert len(run.stderr.strip().splitlines()) == 1 and "display" in run.stderr.lower()


def test_shell_view_runs_under_xvfb(xvfb_env, tmp_path):
    run = subprocess.run([sys.executable, "-m", "forcetrace.cli", "shell", "--view", "--db",
                          str(tmp_path / "v.db")], input="h\ns\nq\n", env=xvfb_env,
                         capture_output=True, text=True, timeout=90)
    assert run.returncode == 0, run.stderr[-2000:]
    assert "hand" in run.stdout and "Traceback" not in run.stdout + run.stderr


@needs_gl
def test_pictures_with_a_contour_carry_its_legend(ws):
    """The top-left corner gets the legend's light box only when a contour is drawn."""
    overlay = Overlay(contour_base_m=probe_path_m(ws, 10), force_at_m=probe_path_m(ws, 10)[-1],
                      force_base_n=np.array([2.78, 0.0, 0.0]))
    with WorkstationCamera(ws, camera="closeup", size=SIZE) as view:
        bare, drawn = view.picture(), view.picture(overlay)
    corner = (slice(8, 30), slice(8, 60))
    assert drawn[corner].mean() > bare[corner].mean() + 40  # white box over the dark floor


def test_legend_names_the_contour_and_the_force_with_its_scale():
    from forcetrace.render.caption import legend_lines

    rows = [text for text, _ in legend_lines(points=12, force_oz=10.04)]
    assert rows == ["recorded contour (12 points)", "force on the part 10.0 oz (arrow 5.6 mm/oz)"]
    assert len(legend_lines(points=3, force_oz=None)) == 1


def test_after_contact_the_legend_says_last_contact_and_no_arrow_is_drawn():
    from forcetrace.render.caption import legend_lines
    from forcetrace.render.picture import contour_overlay

    rows = [text for text, _ in legend_lines(points=12, force_oz=None, last_contact_oz=13.94)]
    assert rows == ["recorded contour (12 points)", "last contact 13.9 oz (probe lifted off)"]
    p, f = np.zeros((3, 3)), np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [3.0, 4.0, 0.0]])
    lifted = contour_overlay(p, f, in_contact=False)
    assert lifted.force_base_n is None and lifted.force_at_m is None
    assert np.array_equal(lifted.last_contact_n, f[-1]) and len(lifted.contour_base_m) == 3


@needs_gl
def test_the_closing_frame_of_a_video_has_no_force_arrow(ws, tmp_path):
    """The last frame: the force arrow's green nowhere, the contour's blue still there."""
    from PIL import Image

    from forcetrace.render.scene import FORCE_RGBA

    path = tmp_path / "trace.gif"
    with VideoRecorder(ws, path, fps=10, size=(320, 240), camera="top", every=100) as video:
        for point in points_of(probe_path_m(ws, 6)):
            video.on_point(point)
    green = np.array([int(round(255 * c)) for c in FORCE_RGBA[:3]])
    with Image.open(path) as gif:
        gif.seek(0)
        first = np.asarray(gif.convert("RGB"), dtype=int)
        gif.seek(gif.n_frames - 1)
        last = np.asarray(gif.convert("RGB"), dtype=int)
    near_green = lambda rgb: int(np.sum(np.all(np.abs(rgb - green) < 40, axis=-1)))  # noqa: E731
    assert near_green(first) > 20 and near_green(last) == 0
