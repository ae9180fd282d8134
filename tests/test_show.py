"""Seeing a plan (``rodplan show``): headless images of the right size, with the rod in them."""

import os
import shutil

import numpy as np
import pytest
from conftest import rodplan_cli
from PIL import Image

from rodplan import plots

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def _rodplan(*args, cwd=ROOT):
    env = dict(os.environ, MPLBACKEND="", DISPLAY="")  # nothing may need a display
    return rodplan_cli(*args, cwd=cwd, env=env)


@pytest.fixture(scope="module", params=["figure1", "obstacles"])
def planned(request, tmp_path_factory):
    out = tmp_path_factory.mktemp(request.param)
    r = _rodplan("plan", f"configs/{request.param}.yaml", "--out", str(out), "--time", "20",
                 "--show", "--quiet")
    assert r.returncode == 0, r.stderr
    return request.param, str(out)


#: Tests of ``rodplan show``'s own options and errors, which do not depend on what was planned:
#: on the obstacles plan too only with the slow tests.
FIGURE1_ONLY = pytest.mark.parametrize(
    "planned", ["figure1", pytest.param("obstacles", marks=pytest.mark.slow)], indirect=True)


def _rgb(path):
    return np.asarray(Image.open(path).convert("RGB")).astype(int)


def _rod_pixels(img):
    """Pixels in the rod's colour (orange, shaded by depth: red high, green half, blue low)."""
    r, g, b = img[..., 0], img[..., 1], img[..., 2]
    return (r > 120) & (g > 0.35 * r) & (g < 0.65 * r) & (b < 0.25 * r)


def test_storyboard_has_the_rod_in_every_frame(planned):
    name, out = planned
    png = os.path.join(out, "storyboard.png")
    img = _rgb(png)
    assert img.shape == (930, 1280, 3)  # 4 x 3 frames of 3.2 x 3.1 inches at 100 dpi
    rod = _rod_pixels(img)
    # every one of the 12 panels shows the rod, and the background is not rod-coloured
    rows, cols = 3, 4
    h0 = int(0.08 * img.shape[0])
    ph, pw = (img.shape[0] - h0) // rows, img.shape[1] // cols
    for i in range(rows):
        for j in range(cols):
            panel = rod[h0 + i * ph:h0 + (i + 1) * ph, j * pw:(j + 1) * pw]
            assert panel.sum() > 200, (i, j, panel.sum())
    assert rod.mean() < 0.2


def test_obstacles_are_drawn(planned, tmp_path):
    """The same output drawn with and without its obstacles: they add their blue pixels."""
    name, out = planned
    o = plots.load_plan_output(out)

    def bluish(png):
        img = _rgb(png)
        r, g, b = img[..., 0], img[..., 1], img[..., 2]
        return int(((b > r + 25) & (b > g + 10)).sum())

    with_obstacles = bluish(plots.storyboard(o, str(tmp_path / "with.png")))
    o.obstacles = []
    without = bluish(plots.storyboard(o, str(tmp_path / "without.png")))
    if name == "obstacles":
        assert with_obstacles - without > 1000  # a sphere of radius 0.05 in each of 12 frames
    else:
        assert with_obstacles == without


@FIGURE1_ONLY
def test_show_writes_storyboard_chart_and_gif(planned, tmp_path):
    name, out = planned
    gif = tmp_path / "anim.gif"
    r = _rodplan("show", out, "--png", str(tmp_path / "s.png"), "--chart",
                 str(tmp_path / "c.png"), "--gif", str(gif), "--frames", "8")
    assert r.returncode == 0, r.stderr
    chart = _rgb(tmp_path / "c.png")
    assert chart.shape == (550, 800, 3)
    assert (chart.std(axis=2) > 30).mean() > 0.005  # coloured curves, not a blank page
    with Image.open(gif) as im:
        assert im.n_frames == 8
        assert im.size == (500, 500)
        im.seek(3)
        frame = np.asarray(im.convert("RGB")).astype(int)
    assert _rod_pixels(frame).sum() > 100


@FIGURE1_ONLY
def test_gif_without_a_file_name_goes_to_the_out_dir(planned, tmp_path, capsys):
    from rodplan.cli import main

    name, out = planned
    d = tmp_path / "o"
    shutil.copytree(out, d)
    assert main(["show", str(d), "--gif", "--frames", "1"]) == 2
    assert capsys.readouterr().err == "rodplan: --frames: must be an integer >= 2, got '1'\n"
    assert main(["show", str(d), "--gif", "--frames", "3"]) == 0
    assert f"{d / 'animation.gif'}" in capsys.readouterr().out
    with Image.open(d / "animation.gif") as im:
        assert im.n_frames == 3


def test_positions_in_shapes_match_the_gripper(planned):
    """What is drawn is consistent: the rod's last node is where the moving gripper is."""
    _, out = planned
    o = plots.load_plan_output(out)
    assert np.allclose(o.positions[:, -1, :], o.gripper[:, :3], atol=1e-6)
    assert np.allclose(o.positions[:, 0, :], o.base_pose[:3, 3], atol=1e-9)


@FIGURE1_ONLY
@pytest.mark.parametrize("damage", ["missing_dir", "no_shapes", "truncated_path", "bad_json"])
def test_bad_out_dir_is_one_line_error(planned, tmp_path, damage, capsys):
    """In this process (the exit status and stderr are cli.main's; a fresh process is tested
    by test_mp4_without_ffmpeg_or_bad_suffix_is_an_error)."""
    from rodplan.cli import main

    _, out = planned
    d = tmp_path / "o"
    if damage != "missing_dir":
        shutil.copytree(out, d)
    if damage == "no_shapes":
        os.remove(d / "shapes.npz")
    elif damage == "truncated_path":
        lines = (d / "path.csv").read_text().splitlines()
        (d / "path.csv").write_text("\n".join(lines[: len(lines) // 2]) + "\n")
    elif damage == "bad_json":
        (d / "summary.json").write_text("{ half")
    assert main(["show", str(d)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("rodplan: ")


@FIGURE1_ONLY
def test_mp4_without_ffmpeg_or_bad_suffix_is_an_error(planned, tmp_path):
    _, out = planned
    r = _rodplan("show", out, "--png", str(tmp_path / "s.png"), "--gif", str(tmp_path / "a.avi"))
    assert r.returncode == 2 and "gif or .mp4" in r.stderr
    assert not (tmp_path / "a.avi").exists()
