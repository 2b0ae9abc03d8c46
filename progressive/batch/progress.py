"""A batch's progress: one bar on a terminal (tqdm), else a plain line every few seconds, and
each job's start and end handed to an ``on_event`` callback (:func:`run_batch`'s)."""

from __future__ import annotations

import sys
import threading
import time

#: Seconds between plain progress lines when stderr is not a terminal.
PLAIN_LINE_INTERVAL_S = 5.0


class _Tracker:
    """Job counts for the progress bar, fed by the workers' start events (from any thread)."""

    def __init__(self, total: int, progress: bool, log, initial: int = 0, on_event=None):
        self.on_event = on_event
        self.lock = threading.Lock()
        self.running: set[str] = set()
        self.ended: set[str] = set()
        self.starts: dict[str, int] = {}
        self.counts = {"done": 0, "skipped": 0, "failed": 0, "interrupted": 0, "cancelled": 0}
        self.log = log
        self.bar = None
        self.total = total
        # Not a terminal (a log file, a pipe): plain lines now and then, not bar redraws.
        self.plain = progress and not sys.stderr.isatty()
        self._last_line: float | None = None
        if self.plain:
            self.counts["skipped"] = initial
        elif progress:
            from tqdm.auto import tqdm

            # Jobs skipped before the start count as done at once, not in the rate (ETA).
            self.bar = tqdm(
                total=total, initial=initial, desc="batch", unit="job", dynamic_ncols=True
            )
            self.counts["skipped"] = initial
            self.refresh()

    def message(self, text: str) -> None:
        if self.log is None:
            return
        if self.bar is None:
            self.log(text)
            return
        from tqdm.auto import tqdm

        with tqdm.external_write_mode():
            self.log(text)

    def started(self, event) -> None:
        msg = event[1] if isinstance(event, tuple) else event
        if not isinstance(msg, dict) or msg.get("op") != "start":
            return
        with self.lock:
            if msg["job"] not in self.ended:  # events may come after the job's result
                self.running.add(msg["job"])
            self.starts[msg["job"]] = self.starts.get(msg["job"], 0) + 1
        self._emit(msg)

    def _emit(self, msg: dict) -> None:
        if self.on_event is not None:
            try:
                self.on_event(dict(msg))
            except Exception:  # an observer never stops the batch
                pass

    def finished(self, name: str, status: str) -> None:
        with self.lock:
            self.running.discard(name)
            self.ended.add(name)
            self.counts[status] += 1
        self._emit({"op": "finished", "job": name, "status": status})
        if self.bar is not None:
            self._postfix()
            self.bar.update(1)
        elif self.plain:
            self._plain_line(final=False)

    def _counts_text(self) -> str:
        with self.lock:
            c = self.counts
            return (
                f"done {c['done']}, skipped {c['skipped']}, running {len(self.running)}, "
                f"failed {c['failed']}"
            )

    def _plain_line(self, *, final: bool) -> None:
        now = time.monotonic()
        if final or self._last_line is None or now - self._last_line >= PLAIN_LINE_INTERVAL_S:
            self._last_line = now
            ended = sum(self.counts.values())
            self.message(f"{ended}/{self.total} jobs: {self._counts_text()}")

    def _postfix(self) -> None:
        self.bar.set_postfix_str(self._counts_text(), refresh=False)

    def refresh(self) -> None:
        if self.bar is not None:
            self._postfix()
            self.bar.refresh()

    def close(self) -> None:
        if self.bar is not None:
            self._postfix()
            self.bar.close()  # draws the final state once
        elif self.plain:
            self._plain_line(final=True)


def _stderr_log(text: str) -> None:
    print(text, file=sys.stderr, flush=True)
