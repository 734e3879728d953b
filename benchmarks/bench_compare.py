"""Wall time of `eatrun compare` of the three methods on one Table 1 case, figures included."""

from __future__ import annotations

import subprocess
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

with tempfile.TemporaryDirectory() as d:
    t0 = time.perf_counter()
    subprocess.run(["eatrun", "compare", str(ROOT / "scenarios" / "pvtol_delayed.yaml"), "--methods", "tt,ndeat,sdeat",
                    "--out", f"{d}/cmp"], check=True, capture_output=True)
    print(f"eatrun compare, 3 methods, pvtol_delayed, figures + MCAP: {time.perf_counter() - t0:.2f} s")
