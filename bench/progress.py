"""Per-case progress of the benchmarks, shown by `python -m bench`.

A benchmark module marks its cases as it runs them: `for size in progress.cases(sizes): ...`, or
`progress.total(n)` then `progress.step("label")` at the start of each. Run on its own (no
reporter installed), these calls do nothing. The reporter is a rich live display on a terminal
and one plain line per case otherwise (CI logs): at most one a second, and one a minute during a
long case.
"""

from __future__ import annotations

import contextvars
import sys
import threading
import time
from collections.abc import Callable, Iterable, Iterator, Sized
from typing import Any, Protocol, TextIO, TypeVar

__all__ = ["Reporter", "PlainReporter", "RichReporter", "reporter", "installed", "cases", "step", "total"]

T = TypeVar("T")


class Reporter(Protocol):
    def module(self, name: str, index: int, count: int) -> None: ...

    def total(self, n: int | None) -> None: ...

    def step(self, label: str) -> None: ...

    def module_done(self, name: str, ok: bool, seconds: float) -> None: ...

    def close(self) -> None: ...


_current: contextvars.ContextVar[Reporter | None] = contextvars.ContextVar("bench_progress", default=None)


class installed:
    """`with installed(reporter): ...` makes the progress calls below report to it."""

    def __init__(self, rep: Reporter) -> None:
        self.rep = rep
        self.token: contextvars.Token[Reporter | None] | None = None

    def __enter__(self) -> Reporter:
        self.token = _current.set(self.rep)
        return self.rep

    def __exit__(self, *exc: object) -> None:
        if self.token is not None:
            _current.reset(self.token)
        self.rep.close()


def total(n: int | None) -> None:
    rep = _current.get()
    if rep is not None:
        rep.total(n)


def step(label: str) -> None:
    rep = _current.get()
    if rep is not None:
        rep.step(label)


def cases(items: Iterable[T], label: Callable[[T], str] = str) -> Iterator[T]:
    """The items, each reported as a case as it begins (the count is known if `items` has a length)."""
    total(len(items) if isinstance(items, Sized) else None)
    for item in items:
        step(label(item))
        yield item


class PlainReporter:
    """Lines for logs: `[2/10] bench_planner 3/8 s150 p2p_floors (41 s)`, at most one a `every` seconds."""

    def __init__(self, out: TextIO = sys.stderr, every: float = 1.0,
                 clock: Callable[[], float] = time.monotonic, heartbeat: float | None = 60.0) -> None:
        self.out, self.every, self.clock = out, every, clock
        self.name, self.index, self.count = "", 0, 0
        self.n: int | None = None
        self.done = 0
        self.t0 = self.last = 0.0
        self.label = ""
        self.lock = threading.Lock()
        self.stopped = threading.Event()
        if heartbeat:  # a long case (Pellet on a big map: minutes) still shows a line now and then
            threading.Thread(target=self._beat, args=(heartbeat,), daemon=True).start()

    def _beat(self, every: float) -> None:
        while not self.stopped.wait(every):
            with self.lock:
                if self.name and self.clock() - self.last >= every:
                    self._line(f"[{self.index + 1}/{self.count}] {self.name} still on {self.label or 'its work'} "
                               f"({self.clock() - self.t0:.0f} s)")
                    self.last = self.clock()

    def module(self, name: str, index: int, count: int) -> None:
        with self.lock:
            self.name, self.index, self.count, self.n, self.done, self.label = name, index, count, None, 0, ""
            self.t0 = self.clock()
            self.last = -1e9
            self._line(f"[{index + 1}/{count}] {name} ...")
            self.last = self.t0

    def total(self, n: int | None) -> None:
        with self.lock:
            self.n, self.done = n, 0

    def step(self, label: str) -> None:
        with self.lock:
            self.done += 1
            self.label = label
            now = self.clock()
            if now - self.last >= self.every or self.done == 1 or (self.n is not None and self.done == self.n):
                of = f"/{self.n}" if self.n else ""
                self._line(f"[{self.index + 1}/{self.count}] {self.name} {self.done}{of} {label} "
                           f"({now - self.t0:.0f} s)")
                self.last = now

    def module_done(self, name: str, ok: bool, seconds: float) -> None:
        with self.lock:
            self._line(f"[{self.index + 1}/{self.count}] {name} {'ok' if ok else 'FAILED'} in {seconds:.1f} s")
            self.name = ""

    def _line(self, text: str) -> None:
        self.out.write(text + "\n")
        self.out.flush()

    def close(self) -> None:
        self.stopped.set()


class RichReporter:
    """A live display on a terminal: the benchmarks done and the current one's cases."""

    def __init__(self, out: TextIO = sys.stderr) -> None:
        from rich.console import Console
        from rich.progress import (
            BarColumn,
            MofNCompleteColumn,
            Progress,
            SpinnerColumn,
            TextColumn,
            TimeElapsedColumn,
        )

        self.progress = Progress(SpinnerColumn(), TextColumn("{task.description:<34}"), BarColumn(),
                                 MofNCompleteColumn(), TimeElapsedColumn(), TextColumn("{task.fields[case]}"),
                                 console=Console(file=out), transient=False)
        self.progress.start()
        self.modules: Any = None
        self.cases: Any = None
        self.started = 0  # cases begun in the current benchmark

    def module(self, name: str, index: int, count: int) -> None:
        if self.modules is None:
            self.modules = self.progress.add_task("benchmarks", total=count, case="")
        self.progress.update(self.modules, completed=index, case=name)
        if self.cases is not None:
            self.progress.remove_task(self.cases)
        self.cases = self.progress.add_task(f"  {name}", total=None, case="")
        self.started = 0

    def total(self, n: int | None) -> None:
        if self.cases is not None:
            self.progress.reset(self.cases, total=n, case="")
            self.started = 0

    def step(self, label: str) -> None:
        if self.cases is not None:
            if self.started:  # the previous case is done as this one begins
                self.progress.advance(self.cases)
            self.started += 1
            self.progress.update(self.cases, case=label)

    def module_done(self, name: str, ok: bool, seconds: float) -> None:
        if self.cases is not None:
            self.progress.update(self.cases, description=f"  {name} {'ok' if ok else 'FAILED'} {seconds:.0f} s",
                                 case="")
            task = next(t for t in self.progress.tasks if t.id == self.cases)
            if task.total is not None:
                self.progress.update(self.cases, completed=task.total)
            self.progress.stop_task(self.cases)
            self.cases = None
        if self.modules is not None:
            self.progress.advance(self.modules)

    def close(self) -> None:
        self.progress.stop()


def reporter(kind: str = "auto", out: TextIO = sys.stderr) -> Reporter:
    """rich on a terminal (or `kind="rich"`), plain lines otherwise (or `kind="plain"`)."""
    if kind == "rich" or (kind == "auto" and out.isatty()):
        try:
            return RichReporter(out)
        except ImportError:
            pass
    return PlainReporter(out)
