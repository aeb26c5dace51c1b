"""``prefetched(items, size)``: iterate ``items`` in a background thread, ``size`` items ahead.

For producers whose work releases the GIL (PyAV decoding, OpenCV resizing): the consumer's own work then
runs beside them on another core. Items arrive in order; an exception in the producer is raised in the
consumer at the point it occurred in the sequence; closing the consumer's iterator early (``break``, an
exception, garbage collection) stops the producer at its next item and closes ``items``.
"""

from __future__ import annotations

import queue
import threading
from collections.abc import Iterable, Iterator
from typing import TypeVar

T = TypeVar("T")

_END = object()


def prefetched(items: Iterable[T], size: int = 4) -> Iterator[T]:
    """Yield the items of ``items`` as a background thread produces them (at most ``size`` waiting)."""
    q: queue.Queue = queue.Queue(maxsize=max(1, int(size)))
    stop = threading.Event()

    def put(x: object) -> bool:
        while not stop.is_set():
            try:
                q.put(x, timeout=0.05)
                return True
            except queue.Full:
                continue
        return False

    def run() -> None:
        it = iter(items)
        try:
            for x in it:
                if not put((x, None)):
                    return
            put((_END, None))
        except BaseException as err:  # handed to the consumer
            put((_END, err))
        finally:
            close = getattr(it, "close", None)
            if close is not None:
                close()

    worker = threading.Thread(target=run, name="prefetch", daemon=True)
    worker.start()
    try:
        while True:
            x, err = q.get()
            if x is _END:
                if err is not None:
                    raise err
                return
            yield x
    finally:
        stop.set()
        worker.join(timeout=5.0)
