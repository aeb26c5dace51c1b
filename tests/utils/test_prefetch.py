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
    time.sleep(0.2)
    assert 4 <= len(produced) <= 6  # ran ahead, bounded by the queue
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
