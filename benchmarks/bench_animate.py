"""Time ``eatrun animate`` on the delayed case (scenarios/pvtol_delayed.yaml under tt, ndeat and
sdeat, 7.5 s): the default GIF (25 fps, 960 px) and the reproduction report's (10 fps, 720 px).

    python benchmarks/bench_animate.py [--repeat 3] [--folder COMPARE_FOLDER]

Without ``--folder`` the compare folder is made first in a temporary folder (not timed). Each
animation is written ``--repeat`` times; the median wall time (with min and max) is printed,
then a breakdown of the default one (loading the runs, setting the figure up, drawing the
frames, GIF encoding), the frame count, size and file size, against the goal of a few seconds.
"""

from __future__ import annotations

import argparse
import io
import statistics
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from eatrun.commands.compare import compare
from eatrun.report import animate as an
from eatrun.scenario.load import load_scenario

GOAL_S = 5.0
"""'A few seconds' for the default GIF of the delayed case (issue 18)."""


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--folder", type=Path, default=None)
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        folder = args.folder
        if folder is None:
            folder = Path(tmp) / "delayed"
            compare(load_scenario(ROOT / "scenarios" / "pvtol_delayed.yaml"), ["tt", "ndeat", "sdeat"], folder,
                    mcap=False, figures=False, progress=False)
        for label, fps, width in (("default (25 fps, 960 px)", 25, 960), ("report (10 fps, 720 px)", 10, 720)):
            out = Path(tmp) / f"flight-{fps}.gif"
            times, info = [], None
            for _ in range(args.repeat):
                t0 = time.perf_counter()
                info = an.animate(folder, out, fps=fps, width=width, force=True)
                times.append(time.perf_counter() - t0)
            assert info is not None
            print(f"{label:<26} median {statistics.median(times):5.2f} s (min {min(times):.2f}, max {max(times):.2f}, "
                  f"n={len(times)}): {info.frames} frames, {info.width}x{info.height} px, "
                  f"{out.stat().st_size / 1e3:.0f} kB")
        t0 = time.perf_counter()
        runs = an.load_runs_for_animation(folder)
        t1 = time.perf_counter()
        frames = an._frames_of(runs, 25, 960)
        t2 = time.perf_counter()
        rgb = [frames.rgb(k) for k in range(len(frames.times))]
        t3 = time.perf_counter()
        del rgb
        an._write_gif(frames, len(frames.times), 25, io.BytesIO())  # draws again, then encodes
        t4 = time.perf_counter()
        n = len(frames.times)
        print(f"  load the runs {t1 - t0:.2f} s, figure set-up {t2 - t1:.2f} s, draw {n} frames {t3 - t2:.2f} s "
              f"({(t3 - t2) / n * 1e3:.1f} ms a frame), GIF encode {t4 - t3 - (t3 - t2):.2f} s")
        print(f"goal: the default GIF in a few seconds (< {GOAL_S:g} s)")


if __name__ == "__main__":
    main()
