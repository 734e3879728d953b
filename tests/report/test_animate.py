"""Tests of eatrun.report.animate (``eatrun animate``): frames, sizes, determinism, the vehicle's
drawn attitude, MP4 through ffmpeg, and bad inputs."""

from __future__ import annotations

import math
import os
import stat
import sys
from pathlib import Path

import numpy as np
import pytest
from PIL import Image
from typer.testing import CliRunner

from eatrun.cli import app
from eatrun.errors import OutputError
from eatrun.report import animate as an

ROOT = Path(__file__).resolve().parents[2]
runner = CliRunner()


def _simulate(folder: Path, scenario: str, *sets: str, code: int = 0) -> None:
    args = ["simulate", str(ROOT / "scenarios" / scenario), "--out", str(folder), "--no-mcap"]
    for s in sets:
        args += ["--set", s]
    res = runner.invoke(app, args)
    assert res.exit_code == code, res.output


@pytest.fixture(scope="module")
def compare_folder(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A compare folder by hand: tt/, ndeat/, sdeat/ run folders of a 0.5 s PVTOL flight."""
    folder = tmp_path_factory.mktemp("cmp") / "delayed"
    for method in ("tt", "ndeat", "sdeat"):
        _simulate(folder / method, "pvtol_delayed.yaml", "simulation.duration=0.5", f"tracking.method={method}")
    return folder


def _frames(path: Path) -> list[np.ndarray]:
    with Image.open(path) as im:
        out = []
        for k in range(im.n_frames):
            im.seek(k)
            out.append(np.asarray(im.convert("RGB")))
        return out


def test_the_gif_has_one_frame_per_step_at_the_given_size(compare_folder: Path, tmp_path: Path) -> None:
    out = tmp_path / "flight.gif"
    info = an.animate(compare_folder, out, fps=10, width=600)
    assert info.frames == 6 == math.floor(0.5 * 10) + 1  # t = 0, 0.1, ..., 0.5 s
    assert (info.width, info.height) == (600, info.height) and info.height % 2 == 0 and info.fps == 10
    with Image.open(out) as im:
        assert im.format == "GIF" and im.n_frames == 6 and im.size == (600, info.height)
        assert im.info["loop"] == 0 and im.info["duration"] == 100
    frames = _frames(out)
    assert all(f.shape == (info.height, 600, 3) for f in frames)
    assert all(not np.array_equal(a, b) for a, b in zip(frames, frames[1:]))  # the clock at least moves
    drawn = an._frames_of(an.load_runs_for_animation(compare_folder), 10, 600)
    for k in (0, 5):  # the GIF holds the drawn frames, in at most 64 colours
        assert np.abs(frames[k].astype(int) - drawn.rgb(k).astype(int)).mean() < 1.0
        assert len(np.unique(frames[k].reshape(-1, 3), axis=0)) <= an.GIF_COLORS


def test_the_same_input_gives_the_same_bytes(compare_folder: Path, tmp_path: Path) -> None:
    a, b = tmp_path / "a.gif", tmp_path / "b.gif"
    an.animate(compare_folder, a, fps=10, width=480)
    an.animate(compare_folder, b, fps=10, width=480)
    assert a.read_bytes() == b.read_bytes()
    c = tmp_path / "c.gif"
    an.animate(compare_folder / "ndeat", c, fps=10, width=480)  # one run: one panel, another file
    assert c.read_bytes() != a.read_bytes()


def test_one_panel_per_method_side_by_side(compare_folder: Path) -> None:
    runs = an.load_runs_for_animation(compare_folder)
    times = an.frame_times(0.0, 0.5, 10)
    frames = an._Frames([an._track(m, r, times) for m, r in runs.items()], an._desired_path(runs, 0.5), times, 900,
                        "title")
    boxes = [ax.get_window_extent() for ax in frames.fig.axes]
    assert len(boxes) == 3
    assert [round(b.y0) for b in boxes] == [round(boxes[0].y0)] * 3  # one row
    assert boxes[0].x1 < boxes[1].x0 and boxes[1].x1 < boxes[2].x0
    assert [ax.get_xlim() for ax in frames.fig.axes] == [frames.fig.axes[0].get_xlim()] * 3  # same limits
    single = an._Frames([an._track("tt", runs["tt"], times)], an._desired_path(runs, 0.5), times, 900, "t")
    assert len(single.fig.axes) == 1


def test_frame_times_and_interpolation(compare_folder: Path) -> None:
    assert an.frame_times(0.0, 7.5, 25).size == 188  # the delayed case at 25 fps
    assert np.allclose(np.diff(an.frame_times(0.0, 7.5, 25)), 0.04)
    assert an.frame_times(0.0, 0.0, 25).tolist() == [0.0]
    run = an.load_runs_for_animation(compare_folder / "ndeat")["ndeat"]
    times = an.frame_times(0.0, 0.5, 7)
    tr = an._track("ndeat", run, times)
    assert np.array_equal(tr.x, np.interp(times, run.col("t"), run.col("x")))
    assert np.array_equal(tr.theta, np.interp(times, run.col("t"), run.col("theta")))
    assert np.array_equal(tr.ref_r[0], np.interp(times, run.col("t"), run.col("x_des")))
    assert np.array_equal(tr.r_minus_t, np.interp(times, run.col("t"), run.col("r") - run.col("t")))
    assert not tr.ended.any() and tr.trail[0][-1] == run.col("x")[-1]


@pytest.mark.parametrize("theta", [0.0, 0.4, -1.2, 2.5])
def test_the_vehicle_is_drawn_with_its_attitude(theta: float) -> None:
    L = 0.5
    tri, none = an._body("unicycle", 1.0, 2.0, theta, L)
    assert none is None
    assert np.allclose(tri[0], [1.0 + 0.6 * L * math.cos(theta), 2.0 + 0.6 * L * math.sin(theta)])  # nose: heading
    bar, mast = an._body("pvtol", 1.0, 2.0, theta, L)
    assert np.allclose(bar.mean(axis=0), [1.0, 2.0])
    d = bar[1] - bar[0]  # along the body's x axis, of length L
    assert np.allclose(d, [L * math.cos(theta), L * math.sin(theta)])
    up = mast[1] - mast[0]  # along the thrust axis (-sin theta, cos theta)
    assert np.allclose(up / np.linalg.norm(up), [-math.sin(theta), math.cos(theta)])


def test_a_run_that_ended_early_stays_at_its_last_sample(tmp_path: Path) -> None:
    folder = tmp_path / "cmp"
    _simulate(folder / "tt", "integrator_fig3.yaml", "simulation.divergence_bound=2.0", "tracking.method=tt", code=3)
    _simulate(folder / "ndeat", "integrator_fig3.yaml", "simulation.duration=3", "tracking.method=ndeat")
    runs = an.load_runs_for_animation(folder)
    t_end = float(runs["tt"].col("t")[-1])
    assert t_end < 3.0
    times = an.frame_times(0.0, 3.0, 5)
    tr = an._track("tt", runs["tt"], times)
    assert tr.status == "diverged" and np.array_equal(tr.ended, times > t_end)
    assert np.all(tr.x[tr.ended] == runs["tt"].col("x")[-1])
    info = an.animate(folder, tmp_path / "f.gif", fps=5, width=400)
    assert info.frames == 16


def _fake_ffmpeg(bindir: Path, body: str) -> None:
    bindir.mkdir(exist_ok=True)
    exe = bindir / "ffmpeg"
    exe.write_text(f"#!{sys.executable}\nimport sys\n{body}\n")
    exe.chmod(exe.stat().st_mode | stat.S_IXUSR)


def test_mp4_pipes_raw_frames_to_ffmpeg(compare_folder: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    _fake_ffmpeg(tmp_path / "bin", "data = sys.stdin.buffer.read()\n"
                                   "open(sys.argv[-1], 'w').write(' '.join(sys.argv[1:-1]) + '\\n' + str(len(data)))")
    monkeypatch.setenv("PATH", f"{tmp_path / 'bin'}{os.pathsep}{os.environ['PATH']}")
    out = tmp_path / "flight.mp4"
    info = an.animate(compare_folder, out, fps=10, width=480)
    args, size = out.read_text().splitlines()
    assert int(size) == info.frames * info.width * info.height * 3
    assert f"-s {info.width}x{info.height} -r 10 -i -" in args and "-pix_fmt rgb24" in args and "libx264" in args
    assert sorted(p.name for p in tmp_path.iterdir()) == ["bin", "flight.mp4"]  # no temporary file left


def test_a_failing_ffmpeg_is_a_clear_error_and_leaves_nothing(compare_folder: Path, tmp_path: Path,
                                                              monkeypatch: pytest.MonkeyPatch) -> None:
    _fake_ffmpeg(tmp_path / "bin", "sys.stdin.buffer.read()\nsys.stderr.write('Unknown encoder libx264\\n')\n"
                                   "sys.exit(1)")
    monkeypatch.setenv("PATH", f"{tmp_path / 'bin'}{os.pathsep}{os.environ['PATH']}")
    with pytest.raises(OutputError, match=r"flight.mp4: ffmpeg failed \(exit 1\): Unknown encoder libx264"):
        an.animate(compare_folder, tmp_path / "flight.mp4", fps=10, width=480)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["bin"]


def test_the_cli_writes_and_reports(compare_folder: Path, tmp_path: Path) -> None:
    out = tmp_path / "flight.gif"
    res = runner.invoke(app, ["animate", str(compare_folder), "--out", str(out), "--fps", "10", "--width", "400"])
    assert res.exit_code == 0, res.output
    assert res.stdout.startswith(f"{out} written: 6 frames at 10 fps, 400x")
    res = runner.invoke(app, ["animate", str(compare_folder), "--out", str(out), "--fps", "5", "--force"])
    assert res.exit_code == 0, res.output
    with Image.open(out) as im:
        assert im.n_frames == 3 and im.size[0] == an.DEFAULT_WIDTH


BAD = [
    (["{tmp}/missing", "--out", "{tmp}/f.gif"], "error: {tmp}/missing: no such run or compare folder"),
    (["{tmp}/empty", "--out", "{tmp}/f.gif"], "error: {tmp}/empty: no run folders (with metrics.json) inside"),
    (["{cmp}", "--out", "{tmp}/f.avi"], "error: {tmp}/f.avi: unknown animation format '.avi'; allowed: .gif, .mp4"),
    (["{cmp}", "--out", "{tmp}/f"], "error: {tmp}/f: unknown animation format '(none)'; allowed: .gif, .mp4"),
    (["{cmp}", "--out", "{tmp}/old.gif"], "error: {tmp}/old.gif: exists; pass --force to replace it"),
    (["{cmp}", "--out", "{tmp}/f.gif", "--fps", "0"],
     "error: <--fps>: 0 frames per second is out of range; allowed: an integer from 1 to 100"),
    (["{cmp}", "--out", "{tmp}/f.gif", "--width", "10"],
     "error: <--width>: 10 pixels is out of range; allowed: an integer from 160 to 4096"),
    (["{cmp}", "--out", "{tmp}/f.mp4"],
     "error: {tmp}/f.mp4: writing MP4 needs the ffmpeg program, which is not on PATH; install it (Debian/Ubuntu: "
     "apt-get install ffmpeg; conda: conda install ffmpeg; or pip install imageio-ffmpeg and put the executable "
     "it ships on PATH), or write a .gif"),
]


@pytest.mark.parametrize(("args", "message"), BAD, ids=[m.split(": ", 2)[-1][:30] for _, m in BAD])
def test_bad_input_is_exit_2_with_a_clear_message_and_nothing_written(
        compare_folder: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch, args: list[str], message: str) -> None:
    (tmp_path / "empty").mkdir()
    (tmp_path / "old.gif").write_bytes(b"old")
    monkeypatch.setenv("PATH", str(tmp_path / "nothing-here"))  # no ffmpeg
    before = sorted(p.name for p in tmp_path.iterdir())
    res = runner.invoke(app, ["animate", *[a.format(tmp=tmp_path, cmp=compare_folder) for a in args]])
    assert res.exit_code == 2, res.output
    assert res.stderr.strip() == message.format(tmp=tmp_path)
    assert sorted(p.name for p in tmp_path.iterdir()) == before and (tmp_path / "old.gif").read_bytes() == b"old"
