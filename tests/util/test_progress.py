"""Progress lines: plain and throttled off a terminal, a rich bar on one."""

from __future__ import annotations

import io

import pytest

from eatrun.util import progress as P


class _Clock:
    def __init__(self) -> None:
        self.t = 100.0

    def __call__(self) -> float:
        return self.t


class _Tty(io.StringIO):
    def isatty(self) -> bool:
        return True


def test_plain_lines_are_throttled_and_the_last_is_always_written(monkeypatch: pytest.MonkeyPatch) -> None:
    clock = _Clock()
    monkeypatch.setattr(P.time, "monotonic", clock)
    out = io.StringIO()
    p = P.Progress("compare", 4, "runs", stream=out, every_s=5.0, started=clock.t - 4.0)
    clock.t += 2.0
    p.advance(note="tt: completed")  # 6 s after the start: a line (1 run in 6 s)
    clock.t += 1.0
    p.advance()  # 1 s later: throttled
    clock.t += 5.0
    p.advance()  # 5 s after the last line
    clock.t += 0.5
    p.advance(note="sdeat: completed")  # the last step: always
    assert out.getvalue().splitlines() == [
        "compare: 1/4 runs (25 %), 0.167 runs/s, ETA 18 s; tt: completed",
        "compare: 3/4 runs (75 %), 0.25 runs/s, ETA 4 s",
        "compare: 4/4 runs (100 %), 0.32 runs/s, ETA 0 s; sdeat: completed",
    ]
    short = io.StringIO()
    q = P.Progress("animate", 3, "frames", stream=short)
    q.advance()
    q.advance()
    assert short.getvalue() == ""  # a short job writes only its last line
    q.advance()
    assert short.getvalue().startswith("animate: 3/3 frames (100 %)")


def test_eta_before_the_first_step_and_in_minutes(monkeypatch: pytest.MonkeyPatch) -> None:
    clock = _Clock()
    monkeypatch.setattr(P.time, "monotonic", clock)
    p = P.Progress("sweep", 1000, "runs", stream=io.StringIO())
    assert p.eta_s == float("inf") and "ETA -" in p.line()
    clock.t += 10.0
    p.done = 100
    assert p.rate == 10.0 and p.line() == "sweep: 100/1000 runs (10 %), 10 runs/s, ETA 1 min 30 s"


def test_disabled_writes_nothing_and_done_never_passes_total() -> None:
    out = io.StringIO()
    p = P.Progress("animate", 2, "frames", stream=out, enabled=False)
    for _ in range(5):
        p.advance()
    assert out.getvalue() == "" and p.done == 2


def test_a_terminal_gets_the_rich_bar() -> None:
    out = _Tty()
    with P.Progress("reproduce", 3, "experiments", stream=out) as p:
        assert p.tty and p._bar is not None
        for _ in range(3):
            p.advance(note="fig3")
    text = out.getvalue()
    assert "reproduce" in text and "3/3" in text and "experiments/s" in text
    assert p._bar is None  # stopped on exit


def test_the_sweep_progress_is_a_bar_on_a_terminal() -> None:
    from eatrun.sweeps.execute import SweepProgress, progress_printer

    out = _Tty()
    show = progress_printer(out)
    for done in (0, 16, 528, 1000):
        show(SweepProgress(done, 1000, 0, 1.0, 500.0, 1.0, final=done == 1000))
    assert "sweep" in out.getvalue() and "1000/1000" in out.getvalue() and "runs/s" in out.getvalue()
    plain = io.StringIO()
    show = progress_printer(plain)
    show(SweepProgress(1000, 1000, 0, 2.0, 500.0, 0.0, final=True))
    assert plain.getvalue() == "sweep: 1000/1000 runs (100.0 %), 500 runs/s, ETA 0 s\n"
