"""Progress bars (tqdm, the ``progress`` extra): one helper for the command's runs, exports and
sweeps.

* :func:`bar` -- a tqdm bar over a count (exported steps, cases of a sweep), or a silent stand-in
  when tqdm is not installed or the bar is disabled;
* :func:`iterate` -- the items of an iterable, counted on such a bar;
* :class:`RunProgress` -- the solver's ``progress(t, step, iterations)`` callback drawn as a bar
  over simulated time, with the step and the Newton iterations beside it.

Bars go to stderr, only when it is a terminal (tqdm's ``disable=None``) and the work has taken more
than ``delay`` seconds, and are removed when done (``leave=False``): logs and piped output stay
clean, and a short run shows nothing.

>>> with bar(3, "export", enabled=False) as b:
...     for _ in range(3):
...         b.update()
>>> b.n
3
>>> list(iterate(range(3), "cases", enabled=False))
[0, 1, 2]
"""

from __future__ import annotations

import math
import sys

__all__ = ["bar", "iterate", "RunProgress", "available", "DELAY"]

DELAY = 1.0  # seconds before a bar shows: a short run or export shows none


def available() -> bool:
    """Whether tqdm is installed (``pip install 'gebeam[progress]'``)."""
    try:
        import tqdm  # noqa: F401
    except ImportError:
        return False
    return True


class _Silent:
    """What :func:`bar` returns without tqdm or when disabled: counts, draws nothing."""

    def __init__(self, total=None):
        self.total, self.n, self.postfix = total, 0, ""

    def update(self, n=1):
        self.n += n

    def set_postfix_str(self, s="", refresh=True):
        self.postfix = s

    def refresh(self):
        pass

    def close(self):
        pass

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
        return False


def bar(total=None, desc: str | None = None, *, unit: str = "it", enabled: bool = True, stream=None,
        delay: float | None = None, **kw):
    """A progress bar over ``total`` units (tqdm's, on ``stream``, stderr by default), shown only
    when the stream is a terminal and after ``delay`` seconds (default :data:`DELAY`), and erased
    when closed; a silent
    counter when ``enabled`` is false or tqdm is missing.  Use it as a context manager or close it.
    Extra keywords go to :class:`tqdm.tqdm`."""
    if not enabled or not available():
        return _Silent(total)
    from tqdm.auto import tqdm

    stream = sys.stderr if stream is None else stream
    tty = hasattr(stream, "isatty") and stream.isatty()
    delay = DELAY if delay is None else delay
    return tqdm(total=total, desc=desc, unit=unit, file=stream, disable=not tty, delay=delay, leave=False,
                mininterval=0.1, dynamic_ncols=True, **kw)


def iterate(iterable, desc: str | None = None, *, total=None, unit: str = "it", enabled: bool = True, **kw):
    """Yield the items of ``iterable``, counting them on a :func:`bar` (``total`` defaults to its
    length): the export's steps, a sweep's cases."""
    if total is None and hasattr(iterable, "__len__"):
        total = len(iterable)
    with bar(total, desc, unit=unit, enabled=enabled, **kw) as b:
        for item in iterable:
            yield item
            b.update()


class RunProgress:
    """The solver's ``progress(t, step, iterations)`` callback as a bar over simulated time from
    the first step's start to ``t_end`` (a count of steps when ``t_end`` is not known), with the
    step (of ``ceil((t_end - t0) / dt)`` when ``dt`` is given) and the Newton iterations of the last
    step and in all.  ``close()`` (or ``clear()``) removes the bar; a report after it opens a new
    one.  ``steps`` and ``iterations`` count what was reported, shown or not."""

    def __init__(self, t_end=None, dt=None, *, enabled: bool = True, stream=None, delay: float | None = None,
                 desc: str | None = None):
        self.t_end, self.dt = t_end, dt
        self.t0 = None
        self.steps = 0
        self.iterations = 0
        self._kw = {"enabled": enabled, "stream": stream, "delay": delay, "desc": desc}
        self._bar = None

    def _open(self, t):
        self.t0 = t - self.dt if self.dt else t  # the start time: one step before the first report
        if self.t_end is not None:
            span = max(float(self.t_end) - self.t0, 1e-300)
            self._bar = bar(span, unit="T", bar_format="{l_bar}{bar}| {elapsed}<{remaining}{postfix}", **self._kw)
        else:
            self._bar = bar(None, unit="step", **self._kw)

    def __call__(self, t, step, iterations):
        self.iterations += int(iterations)
        self.steps = int(step)
        if self._bar is None:
            self._open(t)
        b = self._bar
        text = f"t = {t:.6g}"
        if self.t_end is not None:
            text += f" / {self.t_end:g}"
            n = math.ceil((self.t_end - self.t0) / self.dt - 1e-9) if self.dt else None
            text += f", step {step}" + (f"/{n}" if n else "")
        else:
            text += f", step {step}"
        b.set_postfix_str(text + f", Newton {iterations} (total {self.iterations})", refresh=False)
        b.update(min(max(t - self.t0, 0.0), b.total) - b.n if self.t_end is not None else 1)

    def close(self):
        """Remove the bar; a later report opens a new one (the next case of an example)."""
        if self._bar is not None:
            self._bar.close()
            self._bar = None

    clear = close
