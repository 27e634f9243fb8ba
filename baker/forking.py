"""The baker's forked pools (the bake's workers, the probes', the prop volumes'), forked only once
the process's other threads are asleep.

A fork copies the memory of every lock but only the forking thread. embree runs its builds and
queries on oneTBB's worker threads, which stay in the process after the work and, for a moment
after each piece of it, still hold TBB's own mutexes (the market's thread-request serializer)
while they go back to sleep. A fork in that moment gives the child a mutex no thread will ever
release, and the child's first embree call (rtcCommitScene of its BVH) waits on it for ever: a
bake hung that way under `make test` on a loaded machine (the child in
tbb::detail::r1::thread_request_serializer::update, the parent in Pool.imap_unordered). So
`fork_pool` first waits, up to SETTLE_TIMEOUT, until every other thread of the process is blocked
(Linux: /proc/self/task state S or D), as baker/atlas.py waits on xatlas's workers before freeing its atlas; a
thread that stays busy longer (one of the caller's own) only costs the wait.
"""

from __future__ import annotations

import multiprocessing as mp
import os
import threading
import time

SETTLE_TIMEOUT = 2.0  # seconds to wait for the other threads to sleep before forking anyway
TASKS = "/proc/self/task"


def threads() -> set[int]:
    """The native ids of the process's threads (empty where /proc cannot tell: not Linux)."""
    try:
        return {int(t) for t in os.listdir(TASKS)}
    except OSError:  # not Linux: no way to look, nothing to wait for
        return set()


def asleep(tid: int) -> bool:
    """The thread is blocked (state S or D), or gone."""
    try:
        with open(f"{TASKS}/{tid}/stat") as f:
            state = f.read().rsplit(")", 1)[1].split()[0]
    except (OSError, IndexError):
        return True
    return state in ("S", "D")


def settle(tids: set[int] | None = None, timeout: float = SETTLE_TIMEOUT) -> bool:
    """Wait until the threads `tids` (default: every thread of the process but the caller) are
    blocked -> whether they were within `timeout` seconds."""
    if tids is None:
        tids = threads() - {threading.get_native_id()}
    deadline = time.monotonic() + timeout
    while not all(asleep(t) for t in tids):
        if time.monotonic() > deadline:
            return False
        time.sleep(0.0005)
    return True


def fork_pool(processes: int, **kwargs):
    """multiprocessing's fork-context Pool of `processes`, forked once the other threads sleep."""
    settle()
    return mp.get_context("fork").Pool(processes, **kwargs)
