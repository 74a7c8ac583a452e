"""OrderedWorker (rig_sim's frame worker): every item handled, in order; a full queue holds the
producer back instead of dropping; a failing handler is reported to the producer."""
from __future__ import annotations

import threading
import time

import pytest

from s2l_drivers.ordered_worker import OrderedWorker, WorkerFailed


def test_every_item_is_handled_in_order_and_close_drains_the_queue():
    got = []
    worker = OrderedWorker(lambda x: (time.sleep(0.001), got.append(x)), depth=3)
    for k in range(200):
        assert worker.put(k)
    worker.close()
    assert got == list(range(200))
    assert worker.handled == 200


def test_a_full_queue_makes_put_wait_and_nothing_is_dropped():
    release = threading.Event()
    got = []

    def handle(x):
        release.wait(5.0)
        got.append(x)
    worker = OrderedWorker(handle, depth=2)
    worker.put(0)                  # taken by the worker, which waits for release
    time.sleep(0.05)
    worker.put(1)
    worker.put(2)                  # the queue is full now
    done = threading.Event()
    threading.Thread(target=lambda: (worker.put(3), done.set()), daemon=True).start()
    assert not done.wait(0.3), "put returned while the queue was full"
    release.set()
    assert done.wait(5.0)
    worker.close()
    assert got == [0, 1, 2, 3]
    peak, waited_s = worker.stats()
    assert peak == 3 and waited_s >= 0.25     # the 4th put found 2 waiting and waited
    assert worker.stats() == (0, 0.0)         # counted again from now


def test_put_gives_up_when_stop_is_set_while_waiting():
    release = threading.Event()
    worker = OrderedWorker(lambda x: release.wait(5.0), depth=1)
    worker.put(0)
    time.sleep(0.05)
    worker.put(1)
    stop = threading.Event()
    threading.Timer(0.1, stop.set).start()
    assert worker.put(2, stop) is False
    release.set()
    worker.close()


def test_a_failing_handler_is_reported_to_the_producer():
    def handle(x):
        if x == 3:
            raise ValueError("bad frame 3")
    worker = OrderedWorker(handle, depth=2)
    with pytest.raises(WorkerFailed, match="ValueError: bad frame 3"):
        for k in range(100):
            worker.put(k)
            time.sleep(0.002)
    with pytest.raises(WorkerFailed):
        worker.close()


def test_depth_must_be_positive():
    with pytest.raises(ValueError, match="depth"):
        OrderedWorker(print, depth=0)
