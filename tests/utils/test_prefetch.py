"""fwstab.utils.prefetch: order, errors where they occurred, and a producer that stops with its consumer."""

from __future__ import annotations

import threading
import time

import pytest

from fwstab.utils.prefetch import prefetched


def test_items_arrive_in_order_and_the_producer_runs_ahead():
    produced = []

    def gen():
        for i in range(20):
            produced.append(i)
            yield i

    it = prefetched(gen(), size=4)
    assert next(it) == 0
    deadline = time.monotonic() + 10.0
    while len(produced) < 5 and time.monotonic() < deadline:  # runs ahead without being asked...
        time.sleep(0.01)
    time.sleep(0.1)
    assert 5 <= len(produced) <= 6  # ...bounded by the queue (4 waiting + 1 blocked in put)
    assert list(it) == list(range(1, 20))


def test_an_error_is_raised_after_the_items_before_it():
    def gen():
        yield 1
        yield 2
        raise ValueError("bad frame 2")

    got = []
    with pytest.raises(ValueError, match="bad frame 2"):
        for x in prefetched(gen()):
            got.append(x)
    assert got == [1, 2]


def test_closing_the_consumer_stops_and_closes_the_producer():
    closed = threading.Event()

    def gen():
        try:
            i = 0
            while True:
                yield i
                i += 1
        finally:
            closed.set()

    before = threading.active_count()
    it = prefetched(gen(), size=2)
    assert next(it) == 0
    it.close()
    assert closed.wait(2.0) and threading.active_count() == before
