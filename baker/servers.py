"""A local Dask cluster's servers (`--dask local[:N]`, baker.cluster): a scheduler and N one-thread
workers, each a process of its own, none of them in the bake's process.

Only the standard library is imported here (dask and distributed in the servers themselves), so
`dirlight bake --dask local` can start the scheduler before it imports numpy: the scheduler's own
start (distributed and its bokeh dashboard, ~1 s of one core) then runs on the core that the
command's imports leave idle (start_scheduler). The workers come from the forkserver
(baker/forkserver.py), which has the baker's modules loaded.
"""

from __future__ import annotations

import os
import time

from baker import forkserver

# to reach the scheduler, and to give up on one lost mid-bake
CONNECT_TIMEOUT = os.environ.get("DIRLIGHT_DASK_TIMEOUT", "20s")
# the local servers poll at these intervals while idle too; at distributed's defaults (20 ms event-loop
# tick, 100 ms memory monitor, 500 ms system monitor, work stealing every 100 ms) they cost ~0.1 of a
# core through the bake, ~0.02 at these (docs/dask.md). A remote cluster keeps its own settings.
LOCAL_QUIET = {"distributed.admin.tick.interval": "1s", "distributed.worker.memory.monitor-interval": "500ms",
               "distributed.admin.system-monitor.interval": "5s",
               # the scheduler queues the pass's tasks and hands them out as workers free up: nothing to steal
               "distributed.scheduler.work-stealing": False,
               # its ReduceReplicas policy (every 2 s) drops the copies a broadcast made on workers that hold
               # no task for them yet, and the pass's tasks then fetch them again from another worker
               "distributed.scheduler.active-memory-manager.start": False}
PRE_SPAWN_ENVIRON = {"MALLOC_TRIM_THRESHOLD_": None, "OMP_NUM_THREADS": 1, "MKL_NUM_THREADS": 1,
                     "OPENBLAS_NUM_THREADS": 1}
SCHEDULER_KWARGS = {"port": 0, "dashboard_address": ":0", "host": "127.0.0.1"}
_EARLY = None  # the scheduler start_scheduler started: ("scheduler", its process, our end of its pipe)


def config() -> dict:
    """The dask settings of the bake's client and of every local server (dotted keys)."""
    return {"distributed.comm.timeouts.connect": CONNECT_TIMEOUT,
            # the workers' statistical profiler samples the task thread every 10 ms under the GIL: it
            # cost the bake's tasks ~1.4x their time
            "distributed.worker.profile.enabled": False, **LOCAL_QUIET}


def silence() -> None:
    """distributed's and tornado's loggers quiet: failures reach the user as one DirlightError."""
    import logging

    for name in ("distributed", "distributed.nanny", "distributed.worker", "distributed.scheduler",
                 "distributed.core", "distributed.comm", "distributed.client",
                 "tornado", "tornado.application"):  # its "Exception in callback" when a lost scheduler resets the socket
        logging.getLogger(name).setLevel(logging.CRITICAL)


def serve(kind: str, conn, settings: dict, kwargs: dict, close_fd: int | None = None) -> None:
    """In a server's process: a distributed Scheduler or Worker, its address sent back on conn, run
    until it is closed or the bake's process is gone (conn at EOF). close_fd: the bake's end of
    the pipe, which a process forked from the bake inherits and must close to see that EOF."""
    import gc

    if close_fd is not None:
        os.close(close_fd)
    # the modules this process was forked with (numba's, distributed's: ~150k objects) out of the
    # cyclic collector's reach: its full collections walked them all, 0.1-0.4 s of each server's
    # CPU in a courtyard bake (scheduler 0.43 s -> 0.09 s, each worker 0.13 s -> 0.01 s), and wrote
    # to every object's header, copying the pages the fork had shared
    gc.freeze()
    # distributed's nannies give their workers MALLOC_TRIM_THRESHOLD_=65536, which fixes glibc's mmap
    # threshold at 128 KiB: every temporary array of a chunk is then mmapped and faulted in afresh
    # (~1.7x a task's time). These servers have no nanny, and glibc read its settings when the
    # process they were forked from started (the bake's own environment); the rest is for libraries
    # loaded later.
    for k, v in PRE_SPAWN_ENVIRON.items():
        if v is None:
            os.environ.pop(k, None)
        else:
            os.environ[k] = str(v)
    import asyncio
    import threading

    import dask
    from distributed import Scheduler, Worker

    dask.config.set(settings)
    silence()

    def orphaned():  # the bake's process died without closing us: so do we
        try:
            conn.recv()
        except (EOFError, OSError):
            pass
        os._exit(0)

    async def run():
        server = await (Scheduler(**kwargs) if kind == "scheduler" else Worker(**kwargs))
        conn.send(server.address)
        threading.Thread(target=orphaned, daemon=True).start()
        await server.finished()

    asyncio.run(run())


def _serve_forked(mine_fd: int, *args) -> None:
    serve(*args, close_fd=mine_fd)


def start_scheduler() -> bool:
    """Fork the local cluster's scheduler from this process now, if it has no other thread, for the
    next LocalServers to take (take_scheduler); it then starts beside this process's own work.
    False when one is waiting already or this process has threads (LocalServers starts one)."""
    global _EARLY
    import multiprocessing

    if _EARLY is not None:
        if _EARLY[1].is_alive():
            return False
        _EARLY[2].close()
        _EARLY = None
    if not forkserver.forkable():
        return False
    ctx = multiprocessing.get_context("fork")
    mine, theirs = ctx.Pipe()
    p = ctx.Process(target=_serve_forked, args=(mine.fileno(), "scheduler", theirs, config(), SCHEDULER_KWARGS),
                    daemon=True, name="dirlight-scheduler")
    p.start()
    theirs.close()
    _EARLY = ("scheduler", p, mine)
    return True


def take_scheduler():
    """The scheduler start_scheduler forked, if it is still running (once), else None."""
    global _EARLY
    early, _EARLY = _EARLY, None
    if early is not None and not early[1].is_alive():
        early[2].close()
        return None
    return early


class LocalServers:
    """A local cluster without distributed's LocalCluster: the scheduler (start_scheduler's, or one
    forked from the forkserver) and n one-thread workers forked from the forkserver, none in the
    bake's own process. (LocalCluster runs the scheduler and the nannies' event loop in the client
    process, whose GIL they then share with the atlas build and the passes' bookkeeping: ~0.5 s of
    a courtyard bake, docs/dask.md.) A worker that dies is started again, as a nanny would (a
    thread blocked on the processes' sentinels, no polling); the scheduler is not: its loss ends
    the bake with one line."""

    def __init__(self, n: int, settings: dict, start_method: str):
        import multiprocessing
        import threading

        self._ctx = multiprocessing.get_context(start_method)
        self._settings = settings
        self.procs, self.conns = [], []
        self.restarts = 0
        self._closing = False
        self._wake_r, self._wake_w = self._ctx.Pipe(duplex=False)
        try:
            early = take_scheduler()
            if early is not None:
                self.procs.append(early[1])
                self.conns.append(early[2])
            started = early or self._start("scheduler", SCHEDULER_KWARGS)
            self.address = self._started(started)
            workers = [self._start_worker(f"local-{i}") for i in range(n)]  # all forked, then awaited
            self.workers = {self._started(s).sentinel: name for s, name in workers}  # sentinel -> name
        except BaseException:
            self.close()
            raise
        self._watch = threading.Thread(target=self._restart_dead, daemon=True, name="dirlight-nanny")
        self._watch.start()

    def _start(self, kind: str, kwargs: dict):
        """Fork one server -> (kind, its process, our end of its pipe); _started waits for it."""
        mine, theirs = self._ctx.Pipe()
        p = self._ctx.Process(target=serve, args=(kind, theirs, self._settings, kwargs), daemon=True,
                              name=f"dirlight-{kind}")
        p.start()
        theirs.close()
        self.procs.append(p)
        self.conns.append(mine)
        return kind, p, mine

    @staticmethod
    def _started(started):
        """The address a server sends once it listens (the scheduler), or its process (a worker)."""
        kind, p, conn = started
        if not conn.poll(60):
            raise RuntimeError(f"the local {kind} did not start within 60 s")
        address = conn.recv()
        return address if kind == "scheduler" else p

    def _start_worker(self, name: str):
        return self._start("worker", {"scheduler_ip": self.address, "nthreads": 1, "name": name,
                                      "host": "127.0.0.1"}), name

    def _restart_dead(self) -> None:
        from multiprocessing.connection import wait

        while not self._closing:
            ready = wait([self._wake_r, *self.workers])
            if self._closing:
                return
            for s in ready:
                if s in self.workers:
                    del self.workers[s]
                    self.restarts += 1
                    try:
                        started, name = self._start_worker(f"local-{len(self.workers)}-r{self.restarts}")
                        self.workers[self._started(started).sentinel] = name
                    except Exception:  # the cluster is closing or the forkserver is gone: the bake's client says so
                        return

    def close(self, timeout: float = 10) -> None:
        self._closing = True
        try:
            self._wake_w.send(None)
        except OSError:
            pass
        watch = getattr(self, "_watch", None)
        if watch is not None:
            watch.join(timeout)
        for c in self.conns:
            c.close()  # each server's watch thread sees EOF and exits
        deadline = time.monotonic() + timeout
        for p in self.procs:
            p.join(max(0.0, deadline - time.monotonic()))
            if p.is_alive():
                p.kill()
                p.join(1)
        self._wake_r.close()
        self._wake_w.close()
