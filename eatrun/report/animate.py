"""``eatrun animate``: an animation of a flight, GIF (Pillow) or MP4 (ffmpeg), from run data.

Nothing here simulates: the frames are drawn from run folders read back with
:mod:`eatrun.io.rundata` (``timeseries.csv``, else ``log.mcap``) and the path rebuilt from the
resolved scenario. A run folder gives one panel; a compare folder one panel per method, side
by side (at most three to a row), all on the same axes limits (equal aspect, x right, y up).

Each panel shows the desired path (grey), the vehicle's trail, the vehicle drawn with its
attitude (PVTOL: its body, a bar of width L turned by the roll theta, with a mast along the
thrust axis (-sin theta, cos theta); unicycle: a triangle pointing along the heading theta;
integrator and other plants: a point on the line), the reference point p_des(r) that the
controller tracks (filled dot, the method's colour) and TT's reference p_des(t) at the same
time (open black circle), and r - t; the figure shows the time stamp. L is 6 % of the larger
side of the axes. A run that ended early (diverged) stays at its last sample, marked as such.

Frames are at t0 + k / fps (k = 0 .. floor((t1 - t0) fps)), t0 and t1 the earliest start and
latest end of the runs, with positions and angles interpolated linearly between samples. The
figure is drawn once; each frame redraws only the moving artists (blitting), and the texts that
change every frame (time stamp, r - t) are stamped from cached glyphs. GIF frames share one
64-colour palette taken from the first frame (Pillow's maximum-coverage quantizer), without
dithering, and pixels unchanged since the previous frame are written transparent: small files,
and the same input gives the same bytes. GIF stores frame delays in 10 ms steps, so 1/fps is
rounded to them. MP4 (H.264, yuv420p) is encoded by the ``ffmpeg`` executable on PATH from raw
RGB frames (matplotlib's PillowWriter and FFMpegWriter are not used: they redraw the whole
figure for every frame).
"""

from __future__ import annotations

import math
import os
import shutil
import subprocess
import tempfile
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from eatrun.errors import OutputError, ScenarioError
from eatrun.io.output import atomic_write
from eatrun.io.rundata import RunData, load_run_data
from eatrun.model.paths import path_positions

FORMATS = (".gif", ".mp4")
DEFAULT_FPS = 25
DEFAULT_WIDTH = 960
MAX_FPS = 100
GIF_COLORS = 64
VEHICLE_FRACTION = 0.06
"""Size L of the drawn vehicle, as a fraction of the larger side of the axes."""
TRAIL_POINTS = 1500
"""At most this many points of a trajectory are drawn as its trail."""
_DPI = 100


@dataclass(frozen=True)
class AnimationInfo:
    """What :func:`animate` wrote."""

    path: Path
    frames: int
    width: int
    height: int
    fps: int
    render_s: float
    """Wall time of drawing and encoding, s."""


@dataclass(frozen=True)
class _Track:
    """One run resampled at the frame times."""

    method: str
    plant: str | None
    x: np.ndarray
    y: np.ndarray
    theta: np.ndarray | None
    ref_r: tuple[np.ndarray, np.ndarray]
    ref_t: tuple[np.ndarray, np.ndarray] | None
    r_minus_t: np.ndarray
    ended: np.ndarray
    """True at the frames after the run's last sample."""
    status: str
    trail: tuple[np.ndarray, np.ndarray]
    """The trajectory (x, y): every sample, or every k-th (and the last) beyond TRAIL_POINTS."""
    sample_of_frame: np.ndarray
    """Index into ``trail`` of the last point at or before each frame."""


def _check_options(out: Path, fps: int, width: int, force: bool) -> str:
    suffix = out.suffix.lower()
    if suffix not in FORMATS:
        raise OutputError(f"{out}: unknown animation format '{out.suffix or '(none)'}'; allowed: "
                          f"{', '.join(FORMATS)}")
    if not isinstance(fps, int) or not 1 <= fps <= MAX_FPS:
        raise ScenarioError(f"{fps} frames per second is out of range", file="<--fps>",
                            allowed=f"an integer from 1 to {MAX_FPS}")
    if not isinstance(width, int) or not 160 <= width <= 4096:
        raise ScenarioError(f"{width} pixels is out of range", file="<--width>", allowed="an integer from 160 to 4096")
    if out.exists() and not force:
        raise OutputError(f"{out}: exists; pass --force to replace it")
    if out.is_dir():
        raise OutputError(f"{out}: is a folder; give a file name ending in {' or '.join(FORMATS)}")
    if suffix == ".mp4" and shutil.which("ffmpeg") is None:
        raise OutputError(f"{out}: writing MP4 needs the ffmpeg program, which is not on PATH; install it "
                          "(Debian/Ubuntu: apt-get install ffmpeg; conda: conda install ffmpeg; or pip install "
                          "imageio-ffmpeg and put the executable it ships on PATH), or write a .gif")
    return suffix


def load_runs_for_animation(folder: Path) -> dict[str, RunData]:
    """Method -> run data of a run folder or of a compare folder's run folders.

    Raises
    ------
    OutputError
        ``folder`` is missing, not a folder, or holds no run folder; a run cannot be read.
    """
    from eatrun.report.tables import find_runs

    folder = Path(folder)
    if not folder.exists():
        raise OutputError(f"{folder}: no such run or compare folder")
    return {method: load_run_data(path) for method, path in find_runs(folder).items()}


def frame_times(t0: float, t1: float, fps: int) -> np.ndarray:
    """t0 + k / fps for k = 0 .. floor((t1 - t0) fps), s."""
    n = int(math.floor((t1 - t0) * fps + 1e-9)) + 1
    return t0 + np.arange(max(n, 1)) / float(fps)


def _positions(run: RunData) -> tuple[np.ndarray, np.ndarray]:
    x = run.col("x")
    return x, run.col("y") if run.has("y") else np.zeros_like(x)


def _track(method: str, run: RunData, times: np.ndarray) -> _Track:
    t = run.col("t")
    x, y = _positions(run)
    ok = np.isfinite(t) & np.isfinite(x) & np.isfinite(y)
    t_ok = t[ok]
    last = float(t_ok[-1]) if t_ok.size else float(t[0])

    def at(v: np.ndarray) -> np.ndarray:
        good = ok & np.isfinite(v)
        if not good.any():
            return np.full(times.shape, np.nan)
        return np.interp(times, t[good], v[good])

    xr = run.col("x_des")
    yr = run.col("y_des") if run.has("y_des") else np.zeros_like(xr)
    pt = path_positions(run.scenario.get("path") or {}, np.minimum(times, max(last, times[0])))
    ref_t = None
    if pt is not None:
        ref_t = (pt[0], pt[1] if run.has("y") else np.zeros_like(pt[0]))
    stride = max(1, math.ceil(t_ok.size / TRAIL_POINTS))
    keep = np.unique(np.append(np.arange(0, t_ok.size, stride), t_ok.size - 1)) if t_ok.size else np.zeros(0, int)
    sample = np.clip(np.searchsorted(t_ok[keep], times, side="right") - 1, 0, max(keep.size - 1, 0))
    return _Track(method=method, plant=run.plant_type, x=at(x), y=at(y),
                  theta=at(run.col("theta")) if run.has("theta") else None,
                  ref_r=(at(xr), at(yr)), ref_t=ref_t, r_minus_t=at(run.col("r") - t),
                  ended=times > last + 1e-9, status=str(run.metrics.get("status", "completed")),
                  trail=(x[ok][keep], y[ok][keep]), sample_of_frame=sample)


def _desired_path(runs: Mapping[str, RunData], t1: float) -> tuple[np.ndarray, np.ndarray]:
    """The path over r from min(0, r) to max(t1, r), rebuilt from a scenario; else the widest logged x_des, y_des."""
    rs = np.concatenate([r.col("r")[np.isfinite(r.col("r"))] for r in runs.values()])
    lo, hi = min(0.0, float(rs.min()) if rs.size else 0.0), max(t1, float(rs.max()) if rs.size else t1)
    grid = np.linspace(lo, hi, int(min(4000, max(2, (hi - lo) / 0.005))))
    for run in runs.values():
        pos = path_positions(run.scenario.get("path") or {}, grid)
        if pos is not None:
            return pos[0], pos[1] if run.has("y") else np.zeros_like(pos[0])
    ref = max(runs.values(), key=lambda r: float(np.nanmax(r.col("r")) - np.nanmin(r.col("r"))))
    return ref.col("x_des"), ref.col("y_des") if ref.has("y_des") else np.zeros_like(ref.col("x_des"))


def _limits(tracks: list[_Track], path: tuple[np.ndarray, np.ndarray]) -> tuple[float, float, float, float]:
    xs = [path[0], *(tr.trail[0] for tr in tracks), *(tr.ref_r[0] for tr in tracks)]
    ys = [path[1], *(tr.trail[1] for tr in tracks), *(tr.ref_r[1] for tr in tracks)]
    x = np.concatenate([v[np.isfinite(v)] for v in xs])
    y = np.concatenate([v[np.isfinite(v)] for v in ys])
    x0, x1 = (float(x.min()), float(x.max())) if x.size else (-1.0, 1.0)
    y0, y1 = (float(y.min()), float(y.max())) if y.size else (-1.0, 1.0)
    span = max(x1 - x0, y1 - y0, 1e-3)
    pad = 0.08 * span
    if y1 - y0 < 0.25 * span:  # a flat flight (integrator, the sine path): room above and below
        mid = 0.5 * (y0 + y1)
        y0, y1 = mid - 0.125 * span, mid + 0.125 * span
    return x0 - pad, x1 + pad, y0 - pad, y1 + pad


def _body(plant: str | None, x: float, y: float, theta: float, size: float) -> tuple[np.ndarray, np.ndarray | None]:
    """Outline of the vehicle (N x 2, data units) and, for the PVTOL, its thrust mast (2 x 2)."""
    c, s = math.cos(theta), math.sin(theta)
    rot = np.array([[c, -s], [s, c]])
    if plant == "unicycle":
        shape = np.array([[0.6, 0.0], [-0.4, 0.35], [-0.4, -0.35]]) * size
        return shape @ rot.T + (x, y), None
    bar = np.array([[-0.5, -0.08], [0.5, -0.08], [0.5, 0.08], [-0.5, 0.08]]) * size
    mast = np.array([[0.0, 0.08], [0.0, 0.45]]) * size
    return bar @ rot.T + (x, y), mast @ rot.T + (x, y)


class _Stamps:
    """Text drawn into frames from cached glyph masks (DejaVu Sans Mono, one cell per character),
    so the texts that change every frame cost a few array operations instead of a text layout."""

    def __init__(self, fontsize: float) -> None:
        em = fontsize * _DPI / 72.0
        self.w, self.h = max(1, round(0.602 * em)), max(1, round(1.35 * em))
        self.fontsize = fontsize
        self.cache: dict[str, np.ndarray] = {}

    def _glyph(self, c: str) -> np.ndarray:
        if c not in self.cache:
            from matplotlib.backends.backend_agg import FigureCanvasAgg
            from matplotlib.figure import Figure

            fig = Figure(figsize=(self.w / _DPI, self.h / _DPI), dpi=_DPI, facecolor="white")
            canvas = FigureCanvasAgg(fig)
            fig.text(0.5, 0.28, c, ha="center", va="baseline", fontsize=self.fontsize, family="DejaVu Sans Mono",
                     color="black")
            canvas.draw()
            rgb = np.asarray(canvas.buffer_rgba())[:, :, 0].astype(np.float32)
            self.cache[c] = 1.0 - rgb / 255.0
        return self.cache[c]

    def draw(self, frame: np.ndarray, text: str, x: int, top: int, right: bool = False) -> None:
        """Blend ``text`` in black into ``frame`` (rows x cols x 3), its top at row ``top``, starting at
        column ``x`` (or ending there, ``right``)."""
        if not text:
            return
        mask = np.concatenate([self._glyph(c) for c in text], axis=1)
        x0 = x - mask.shape[1] if right else x
        r0, c0 = max(top, 0), max(x0, 0)
        r1, c1 = min(top + mask.shape[0], frame.shape[0]), min(x0 + mask.shape[1], frame.shape[1])
        if r1 <= r0 or c1 <= c0:
            return
        m = mask[r0 - top:r1 - top, c0 - x0:c1 - x0, None]
        region = frame[r0:r1, c0:c1].astype(np.float32)
        frame[r0:r1, c0:c1] = np.rint(region * (1.0 - m)).astype(np.uint8)


class _Frames:
    """The figure, its static background and its moving artists; ``rgb(k)`` draws frame k."""

    def __init__(self, tracks: list[_Track], path: tuple[np.ndarray, np.ndarray], times: np.ndarray,
                 width: int, title: str) -> None:
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.figure import Figure
        from matplotlib.lines import Line2D
        from matplotlib.patches import Polygon

        from eatrun.report.plots import method_styles

        self.tracks, self.times = tracks, times
        x0, x1, y0, y1 = _limits(tracks, path)
        self.size = VEHICLE_FRACTION * max(x1 - x0, y1 - y0)
        cols = min(len(tracks), 3)
        rows = math.ceil(len(tracks) / cols)
        panel_w = width / cols
        panel_h = panel_w * min(1.0, max(0.45, (y1 - y0) / (x1 - x0)))
        self.width = int(width) // 2 * 2
        self.height = int(round(rows * panel_h + 70)) // 2 * 2  # even sizes (H.264 yuv420p)
        fig = Figure(figsize=(self.width / _DPI, self.height / _DPI), dpi=_DPI)
        self.canvas = FigureCanvasAgg(fig)
        top = 1.0 - 34.0 / self.height
        bottom = 36.0 / self.height
        fig.subplots_adjust(left=0.05, right=0.99, top=top, bottom=bottom, wspace=0.12, hspace=0.25)
        fig.text(0.01, 1.0 - 6.0 / self.height, title, ha="left", va="top", fontsize=9)
        self.stamps = _Stamps(9.0)
        styles = method_styles(tr.method for tr in tracks)
        self.dyn: list[list[Any]] = []
        for i, tr in enumerate(tracks):
            ax = fig.add_subplot(rows, cols, i + 1)
            ax.set_xlim(x0, x1)
            ax.set_ylim(y0, y1)
            ax.set_aspect("equal", adjustable="box")
            ax.tick_params(labelsize=7)
            ax.grid(True, alpha=0.25)
            st = styles[tr.method]
            ax.set_title(st.label, fontsize=10, color=st.color)
            ax.plot(path[0], path[1], color="0.6", linewidth=4, alpha=0.5, solid_capstyle="round", zorder=1)
            trail, = ax.plot([], [], color=st.color, linewidth=1.2, zorder=2, animated=True)
            body = Polygon(np.zeros((3, 2)), closed=True, facecolor=st.color, edgecolor="black", linewidth=0.6,
                           zorder=5, animated=True)
            ax.add_patch(body)
            mast, = ax.plot([], [], color="black", linewidth=1.2, zorder=5, animated=True)
            point, = ax.plot([], [], marker="o", markersize=7, color=st.color, markeredgecolor="black",
                             linestyle="none", zorder=5, animated=True)
            ref_r, = ax.plot([], [], marker="o", markersize=6, color=st.color, markeredgecolor="black",
                             markeredgewidth=0.6, alpha=0.8, linestyle="none", zorder=4, animated=True)
            ref_t, = ax.plot([], [], marker="o", markersize=9, markerfacecolor="none", markeredgecolor="black",
                             markeredgewidth=1.0, linestyle="none", zorder=4, animated=True)
            self.dyn.append([trail, body, mast, point, ref_r, ref_t])
        handles = [Line2D([], [], color="0.6", linewidth=4, alpha=0.5, label="desired path"),
                   Line2D([], [], marker="o", markersize=6, color="0.3", markeredgecolor="black", linestyle="none",
                          label="p_des(r) (tracked)"),
                   Line2D([], [], marker="o", markersize=9, markerfacecolor="none", markeredgecolor="black",
                          linestyle="none", label="p_des(t) (TT reference)")]
        fig.legend(handles=handles, loc="lower center", ncol=3, fontsize=8, frameon=False)
        self.canvas.draw()
        self.background = self.canvas.copy_from_bbox(fig.bbox)
        self.fig = fig
        self.corners = []  # (column, row) of each panel's lower-left text, rows from the top
        for ax in fig.axes:
            box = ax.get_window_extent()
            self.corners.append((int(box.x0) + 4, self.height - int(box.y0) - 4 - self.stamps.h))

    def rgb(self, k: int) -> np.ndarray:
        """Frame k as an (height, width, 3) uint8 array."""
        self.canvas.restore_region(self.background)
        notes = []
        for tr, (trail, body, mast, point, ref_r, ref_t) in zip(self.tracks, self.dyn):
            j = int(tr.sample_of_frame[k]) + 1
            trail.set_data(tr.trail[0][:j], tr.trail[1][:j])
            x, y = float(tr.x[k]), float(tr.y[k])
            drawn = [trail]
            if math.isfinite(x) and math.isfinite(y):
                if tr.theta is not None and tr.plant in ("pvtol", "unicycle") and math.isfinite(float(tr.theta[k])):
                    outline, stick = _body(tr.plant, x, y, float(tr.theta[k]), self.size)
                    body.set_xy(outline)
                    drawn.append(body)
                    if stick is not None:
                        mast.set_data(stick[:, 0], stick[:, 1])
                        drawn.append(mast)
                else:
                    point.set_data([x], [y])
                    drawn.append(point)
            ref_r.set_data([tr.ref_r[0][k]], [tr.ref_r[1][k]])
            drawn.append(ref_r)
            if tr.ref_t is not None:
                ref_t.set_data([tr.ref_t[0][k]], [tr.ref_t[1][k]])
                drawn.append(ref_t)
            rmt = float(tr.r_minus_t[k])
            notes.append(f"r - t = {rmt:+.3f} s" + (f" ({tr.status}: ended)" if tr.ended[k] else ""))
            for artist in drawn:
                artist.axes.draw_artist(artist)
        frame = np.array(np.asarray(self.canvas.buffer_rgba())[:, :, :3])
        self.stamps.draw(frame, f"t = {self.times[k]:6.2f} s", self.width - 8, 5, right=True)
        for (col, row), note in zip(self.corners, notes):
            self.stamps.draw(frame, note, col, row)
        return frame


def _title(runs: Mapping[str, RunData]) -> str:
    first = next(iter(runs.values()))
    err = (first.scenario.get("initial") or {}).get("error") or {}
    errs = ", ".join(f"e_{k}(0) = {float(v):g}" for k, v in err.items() if isinstance(v, (int, float)) and v)
    return f"{first.name} ({first.plant_type})" + (f": {errs}" if errs else "")


def _write_gif(frames: _Frames, n: int, fps: int, f: Any, tick: Callable[[int], None]) -> None:
    from PIL import Image

    first = Image.fromarray(frames.rgb(0))
    tick(1)
    palette = first.quantize(colors=GIF_COLORS, method=Image.Quantize.MAXCOVERAGE, dither=Image.Dither.NONE)
    images = [first.quantize(palette=palette, dither=Image.Dither.NONE)]
    for k in range(1, n):
        images.append(Image.fromarray(frames.rgb(k)).quantize(palette=palette, dither=Image.Dither.NONE))
        tick(k + 1)
    # optimize: pixels unchanged since the previous frame are written transparent (much smaller files)
    images[0].save(f, format="GIF", save_all=True, append_images=images[1:], duration=round(1000 / fps), loop=0,
                   optimize=True)


def _write_mp4(frames: _Frames, n: int, fps: int, out: Path, tick: Callable[[int], None]) -> None:
    fd, tmp_name = tempfile.mkstemp(prefix=f".{out.stem}.", suffix=".mp4", dir=out.parent)
    os.close(fd)
    tmp = Path(tmp_name)
    cmd = [shutil.which("ffmpeg") or "ffmpeg", "-loglevel", "error", "-y", "-f", "rawvideo", "-pix_fmt", "rgb24",
           "-s", f"{frames.width}x{frames.height}", "-r", str(fps), "-i", "-", "-an", "-c:v", "libx264",
           "-pix_fmt", "yuv420p", "-movflags", "+faststart", str(tmp)]
    try:
        with tempfile.TemporaryFile() as err:
            proc = subprocess.Popen(cmd, stdin=subprocess.PIPE, stdout=subprocess.DEVNULL, stderr=err)
            assert proc.stdin is not None
            try:
                for k in range(n):
                    proc.stdin.write(frames.rgb(k).tobytes())
                    tick(k + 1)
            except BrokenPipeError:
                pass
            finally:
                proc.stdin.close()
            code = proc.wait()
            err.seek(0)
            why = err.read().decode(errors="replace").strip().splitlines()[-3:]
        if code != 0:
            raise OutputError(f"{out}: ffmpeg failed (exit {code}): {' | '.join(why) or 'no message'}")
        os.replace(tmp, out)
    finally:
        tmp.unlink(missing_ok=True)


def _frames_of(runs: Mapping[str, RunData], fps: int, width: int) -> _Frames:
    """The frames of ``runs`` (one panel per method, in :func:`method_styles` order)."""
    from eatrun.report.plots import method_styles

    t0 = min(float(np.nanmin(r.col("t"))) for r in runs.values())
    t1 = max(float(np.nanmax(r.col("t"))) for r in runs.values())
    times = frame_times(t0, t1, fps)
    tracks = [_track(m, runs[m], times) for m in method_styles(runs)]
    return _Frames(tracks, _desired_path(runs, t1), times, width, _title(runs))


def animate(folder: Path, out: Path, fps: int = DEFAULT_FPS, width: int = DEFAULT_WIDTH,
            force: bool = False, progress: Callable[[int, int], None] | None = None) -> AnimationInfo:
    """Write an animation of the run or compare folder ``folder`` to ``out`` (.gif or .mp4).

    Parameters
    ----------
    folder
        A run folder, or a compare folder (one panel per method).
    out
        The file to write, atomically (it appears only complete); its suffix picks the format.
    fps
        Frames per second of simulated time (played at 1x), 1 to 100.
    width
        Width of the animation, pixels (the height follows the panels' aspect).
    force
        Replace ``out`` if it exists.
    progress
        Called as ``progress(frames_done, frames_total)`` after every frame (the CLI's bar).

    Raises
    ------
    OutputError
        Unknown format, ``out`` exists (without ``force``), no ffmpeg for .mp4, ``folder`` is not
        a run or compare folder, or the file cannot be written.
    ScenarioError
        ``fps`` or ``width`` out of range.
    """
    out = Path(out)
    suffix = _check_options(out, fps, width, force)
    runs = load_runs_for_animation(folder)
    for method, run in runs.items():
        if not run.has("t", "r", "x", "x_des"):
            raise OutputError(f"{folder}: run {method!r} lacks the columns an animation needs (t, r, x, x_des)")
    start = time.perf_counter()
    frames = _frames_of(runs, fps, width)
    times = frames.times

    def tick(done: int) -> None:
        if progress is not None:
            progress(done, len(times))

    if suffix == ".gif":
        atomic_write(out, lambda f: _write_gif(frames, len(times), fps, f, tick), mode="wb")
    else:
        _write_mp4(frames, len(times), fps, out, tick)
    return AnimationInfo(path=out, frames=len(times), width=frames.width, height=frames.height, fps=fps,
                         render_s=time.perf_counter() - start)
