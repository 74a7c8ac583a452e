"""A worker thread that handles items one by one in order and never drops one (ROS-free).

rig_sim hands each rendered camera frame to one (track it, publish its MarkerFrame and its
image) so that the simulation loop steps and renders the next frame meanwhile. OpenCV and
MuJoCo's renderer release the GIL, so on two cores the two threads run side by side; in one
thread, rendering + tracking took about the whole 33 ms of a frame on this machine under load.

The queue is bounded and `put` waits while it is full: when the worker falls behind, the
simulation waits for it (back-pressure: rig_sim's pacing shows it as lag) instead of losing a
frame. How long it waited and the longest backlog are kept for the diagnostics.

    worker = OrderedWorker(handle, depth=4, name="frames")
    worker.put(item)          # blocks while 4 items wait; raises WorkerFailed if handle raised
    worker.close()            # handles what is queued, then ends the thread
"""
from __future__ import annotations

import queue
import threading
import time
from collections.abc import Callable
from typing import Any

_END = object()


class WorkerFailed(RuntimeError):
    """The worker's handler raised: the worker stopped; the message names the exception."""


class OrderedWorker:
    """One thread calling ``handle(item)`` for every item put, in the order put.

    Args:
        handle: called in the worker thread with each item. If it raises, the worker stops and
            the next ``put`` (or ``close``) raises WorkerFailed with that exception.
        depth: how many items may wait; ``put`` blocks beyond that (>= 1).
        name: the thread's name.
    """

    def __init__(self, handle: Callable[[Any], None], depth: int = 4, name: str = "ordered_worker"):
        if int(depth) < 1:
            raise ValueError(f"depth must be >= 1, got {depth}")
        self.depth = int(depth)
        self._handle = handle
        self._queue: queue.Queue = queue.Queue(maxsize=self.depth)
        self._lock = threading.Lock()
        self._peak = 0               # most items waiting at a put, since the last stats()
        self._blocked_s = 0.0        # time put() waited for room, since the last stats()
        self.handled = 0             # items handled (the worker thread counts them)
        self.error: BaseException | None = None
        self._thread = threading.Thread(target=self._run, name=name, daemon=True)
        self._thread.start()

    def put(self, item: Any, stop: threading.Event | None = None) -> bool:
        """Queue ``item`` after the items before it, waiting while ``depth`` items wait.

        Args:
            item: what to hand to ``handle``.
            stop: while waiting for room, give up when this is set (shutting down).

        Returns:
            True when queued; False only when ``stop`` was set while the queue was full.

        Raises:
            WorkerFailed: the handler raised (now, or for an earlier item).
        """
        self._raise_if_failed()
        with self._lock:
            self._peak = max(self._peak, self._queue.qsize() + 1)
        try:
            self._queue.put_nowait(item)
            return True
        except queue.Full:
            pass
        t0 = time.monotonic()
        try:
            while True:
                try:
                    self._queue.put(item, timeout=0.05)
                    return True
                except queue.Full:
                    self._raise_if_failed()
                    if stop is not None and stop.is_set():
                        return False
        finally:
            with self._lock:
                self._blocked_s += time.monotonic() - t0

    def stats(self) -> tuple[int, float]:
        """(most items waiting, including the one put, at any put; seconds put() waited for room)
        since the last call, and start counting again."""
        with self._lock:
            out = (self._peak, self._blocked_s)
            self._peak, self._blocked_s = 0, 0.0
        return out

    def close(self, timeout: float = 5.0) -> None:
        """Handle the queued items, then end the thread (waits at most ``timeout`` seconds).

        Raises:
            WorkerFailed: the handler raised.
        """
        if self._thread.is_alive() and self.error is None:
            try:
                self._queue.put(_END, timeout=timeout)
            except queue.Full:
                pass
            self._thread.join(timeout=timeout)
        self._raise_if_failed()

    def _raise_if_failed(self) -> None:
        if self.error is not None:
            raise WorkerFailed(f"{type(self.error).__name__}: {self.error}") from self.error

    def _run(self) -> None:
        while True:
            item = self._queue.get()
            if item is _END:
                return
            try:
                self._handle(item)
            except BaseException as exc:   # reported by put/close in the caller's thread
                self.error = exc
                return
            self.handled += 1
