"""Progress display for long commands that degrades gracefully off a terminal.

`progress` returns a tqdm bar when stderr is a terminal. When it is not (a log file, CI, a
pipe), tqdm's carriage-return redraws would pile up into one enormous line, so a
`LineProgress` prints one short line instead, at most every `interval_s` seconds and once
at the end::

    train: 40/100 eval (40 %), 12.3 s elapsed, ~18 s left, gen 3 best 1.25

With ``quiet=True`` nothing is printed at all. Every variant has the same small interface
(`ProgressBar`): ``update(n)``, ``set_postfix_str(s)``, ``close()`` and ``with``.
"""

from __future__ import annotations

import math
import sys
import time
from collections.abc import Callable
from types import TracebackType
from typing import Any, Protocol, TextIO

__all__ = ["LineProgress", "NullProgress", "ProgressBar", "progress"]

#: Least time between two lines of a `LineProgress` [s].
LINE_INTERVAL_S = 10.0


class ProgressBar(Protocol):
    """What every progress display offers."""

    def update(self, n: int = 1) -> None:
        """Count `n` more units done."""

    def set_postfix_str(self, s: str = "", refresh: bool = True) -> None:
        """Show `s` after the counts (e.g. the best fitness so far)."""

    def close(self) -> None:
        """Finish the display (idempotent)."""

    def __enter__(self) -> ProgressBar: ...

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None: ...


class _Base:
    """Context-manager support shared by the displays."""

    def close(self) -> None:  # pragma: no cover - overridden
        raise NotImplementedError

    def __enter__(self) -> Any:
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.close()


class NullProgress(_Base):
    """Counts nothing and prints nothing (``quiet=True``)."""

    def update(self, n: int = 1) -> None:
        """Ignore the update."""

    def set_postfix_str(self, s: str = "", refresh: bool = True) -> None:
        """Ignore the postfix."""

    def close(self) -> None:
        """Nothing to finish."""


class _TqdmProgress(_Base):
    """A tqdm bar on a terminal stream."""

    def __init__(self, total: int, initial: int, desc: str, unit: str, stream: TextIO) -> None:
        from tqdm import tqdm

        self._bar = tqdm(
            total=total,
            initial=initial,
            desc=desc or None,
            unit=unit,
            file=stream,
            dynamic_ncols=True,
            mininterval=0.5,
            smoothing=0.1,
        )

    def update(self, n: int = 1) -> None:
        """Advance the bar by `n` units."""
        self._bar.update(n)

    def set_postfix_str(self, s: str = "", refresh: bool = True) -> None:
        """Show `s` after the bar."""
        self._bar.set_postfix_str(s, refresh=refresh)

    def close(self) -> None:
        """Close the bar (idempotent)."""
        self._bar.close()


def _duration(seconds: float) -> str:
    """A short duration: ``12.3 s``, ``4 min 05 s``, ``2 h 07 min``."""
    if seconds < 60.0:
        return f"{seconds:.1f} s"
    s = round(seconds)
    if s < 3600:
        return f"{s // 60} min {s % 60:02d} s"
    return f"{s // 3600} h {s % 3600 // 60:02d} min"


class LineProgress(_Base):
    """Periodic one-line progress reports for a stream that is not a terminal.

    Args:
        total: Units of work expected (0 or less: unknown, no percentage or estimate).
        initial: Units already done (e.g. when a run resumes).
        desc: Name printed first (e.g. ``"train"``).
        unit: Unit name (e.g. ``"eval"``).
        stream: Where the lines go.
        interval_s: Least time between two lines [s]; the final line comes regardless.
        clock: Monotonic time source [s] (a seam for tests).
    """

    def __init__(
        self,
        total: int,
        *,
        initial: int = 0,
        desc: str = "",
        unit: str = "eval",
        stream: TextIO,
        interval_s: float = LINE_INTERVAL_S,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        self.total = int(total)
        self.n = int(initial)
        self.desc = desc
        self.unit = unit
        self.postfix = ""
        self._initial = self.n
        self._stream = stream
        self._interval = float(interval_s)
        self._clock = clock
        self._t0 = clock()
        self._last_print = self._t0
        self._printed_n: int | None = None
        self._closed = False

    def line(self, *, final: bool = False) -> str:
        """The current report, e.g. ``desc: 40/100 eval (40 %), 12.3 s elapsed, ~18 s left``.

        Args:
            final: The closing line: no estimate of the time left (work may end early).
        """
        elapsed = self._clock() - self._t0
        head = f"{self.desc}: " if self.desc else ""
        if self.total > 0:
            pct = 100.0 * self.n / self.total
            parts = [f"{head}{self.n}/{self.total} {self.unit} ({pct:.0f} %)"]
        else:
            parts = [f"{head}{self.n} {self.unit}"]
        parts.append(f"{_duration(elapsed)} elapsed")
        done = self.n - self._initial
        if not final and self.total > 0 and 0 < done and self.n < self.total and elapsed > 0.0:
            left = (self.total - self.n) * elapsed / done
            if math.isfinite(left):
                parts.append(f"~{_duration(left)} left")
        if self.postfix:
            parts.append(self.postfix)
        return ", ".join(parts)

    def _emit(self, final: bool = False) -> None:
        print(self.line(final=final), file=self._stream, flush=True)
        self._last_print = self._clock()
        self._printed_n = self.n

    def _maybe_emit(self) -> None:
        if self._clock() - self._last_print >= self._interval:
            self._emit()

    def update(self, n: int = 1) -> None:
        """Count `n` more units; print a line if `interval_s` has passed since the last."""
        if self._closed:
            return
        self.n += int(n)
        self._maybe_emit()

    def set_postfix_str(self, s: str = "", refresh: bool = True) -> None:
        """Append `s` to the following lines (`refresh` is accepted for tqdm's signature)."""
        self.postfix = str(s)
        if refresh and not self._closed:
            self._maybe_emit()

    def close(self) -> None:
        """Print the final line (unless nothing changed since the last one); idempotent."""
        if self._closed:
            return
        self._closed = True
        if self._printed_n != self.n:
            self._emit(final=True)


def _isatty(stream: Any) -> bool:
    try:
        return bool(stream.isatty())
    except (AttributeError, ValueError, OSError):
        return False


def progress(
    total: int,
    *,
    initial: int = 0,
    desc: str = "",
    unit: str = "eval",
    quiet: bool = False,
    stream: TextIO | None = None,
    interval_s: float = LINE_INTERVAL_S,
) -> ProgressBar:
    """A progress display for `total` units of work, on stderr by default.

    Args:
        total: Units of work expected (0 or less when unknown).
        initial: Units already done.
        desc: Short name shown first.
        unit: Unit name (``"eval"``, ``"episode"``, ``"frame"``).
        quiet: Show nothing.
        stream: Output stream; default ``sys.stderr`` (looked up at call time).
        interval_s: Least time between two lines off a terminal [s].

    Returns:
        A tqdm bar on a terminal, a `LineProgress` elsewhere, a `NullProgress` when quiet.
    """
    if quiet:
        return NullProgress()
    out = sys.stderr if stream is None else stream
    if _isatty(out):
        return _TqdmProgress(total, initial, desc, unit, out)
    return LineProgress(
        total, initial=initial, desc=desc, unit=unit, stream=out, interval_s=interval_s
    )
