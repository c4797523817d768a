"""`marta.progress`: tqdm on a terminal, short periodic lines elsewhere, nothing when quiet."""

from __future__ import annotations

import io

from marta.progress import LineProgress, NullProgress, progress


class _Clock:
    def __init__(self) -> None:
        self.t = 0.0

    def __call__(self) -> float:
        return self.t


class _Tty(io.StringIO):
    def isatty(self) -> bool:
        return True


def test_pipe_gets_periodic_short_lines():
    clock = _Clock()
    out = io.StringIO()
    bar = LineProgress(100, desc="train", unit="eval", stream=out, interval_s=10.0, clock=clock)
    with bar:
        for _ in range(40):
            clock.t += 0.1
            bar.update(1)
        assert out.getvalue() == ""  # 4 s in: nothing yet
        clock.t = 12.3
        bar.set_postfix_str("gen 3 best 1.25")
        bar.update(0)
        first = out.getvalue().splitlines()
        assert first == ["train: 40/100 eval (40 %), 12.3 s elapsed, ~18.4 s left, gen 3 best 1.25"]
        clock.t = 13.0
        bar.update(10)  # under 10 s since the last line: silent
        assert len(out.getvalue().splitlines()) == 1
        clock.t = 30.0
        bar.update(50)
    lines = out.getvalue().splitlines()
    assert len(lines) == 2
    assert lines[-1].startswith("train: 100/100 eval (100 %), 30.0 s elapsed")
    assert "left" not in lines[-1]
    assert "\r" not in out.getvalue()
    bar.close()  # idempotent
    assert len(out.getvalue().splitlines()) == 2


def test_final_line_not_repeated_and_resume_estimate():
    clock = _Clock()
    out = io.StringIO()
    bar = LineProgress(200, initial=100, desc="", unit="eval", stream=out, clock=clock)
    clock.t = 20.0
    bar.update(50)  # 50 done in 20 s since the start: 50 left -> ~20 s
    assert out.getvalue() == "150/200 eval (75 %), 20.0 s elapsed, ~20.0 s left\n"
    bar.close()  # nothing new since the last line
    assert len(out.getvalue().splitlines()) == 1


def test_work_that_ends_early_gets_no_estimate_on_its_last_line():
    clock = _Clock()
    out = io.StringIO()
    bar = LineProgress(38, desc="zn", unit="run", stream=out, clock=clock)
    clock.t = 1.3
    bar.update(17)
    bar.close()
    assert out.getvalue() == "zn: 17/38 run (45 %), 1.3 s elapsed\n"


def test_unknown_total_and_long_durations():
    clock = _Clock()
    out = io.StringIO()
    bar = LineProgress(0, desc="x", unit="frame", stream=out, clock=clock)
    clock.t = 3725.0
    bar.update(7)
    bar.close()
    assert out.getvalue() == "x: 7 frame, 1 h 02 min elapsed\n"


def test_progress_picks_the_mode_from_the_stream():
    pipe = io.StringIO()
    bar = progress(10, desc="d", stream=pipe)
    assert isinstance(bar, LineProgress)
    with bar:
        bar.update(10)
    assert pipe.getvalue().startswith("d: 10/10 eval (100 %)")

    tty = _Tty()
    with progress(10, desc="d", unit="episode", stream=tty) as bar:
        assert not isinstance(bar, LineProgress)
        bar.update(4)
        bar.set_postfix_str("best -0.2")
    text = tty.getvalue()
    assert "\r" in text and "4/10" in text and "episode" in text and "best -0.2" in text

    quiet = io.StringIO()
    bar = progress(10, stream=quiet, quiet=True)
    assert isinstance(bar, NullProgress)
    with bar:
        bar.update(5)
        bar.set_postfix_str("x")
    assert quiet.getvalue() == ""


def test_default_stream_is_stderr_at_call_time(capsys):
    with progress(3, desc="s") as bar:
        bar.update(3)
    captured = capsys.readouterr()
    assert captured.out == ""
    assert captured.err.startswith("s: 3/3 eval (100 %)")
