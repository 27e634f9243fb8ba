"""The bake on a Dask cluster (`dirlight bake SCENE --dask ADDRESS | local[:N]`).

The same passes as the local process pool (baker.bake.Workers), run as dask.distributed tasks:

- the integration context (integrate.Work: triangles, texels, lights) goes to every worker once
  per bake, in a worker plugin keyed by the bake key; the plugin builds the embree scene when it
  is set up, and again on a worker that joins (or is restarted) mid-bake;
- each pass's exitant-radiance map is scattered to every worker once (broadcast), and the
  pass's tasks name it, so a task carries only its texel range;
- a task is a run of consecutive seed chunks (baker.bake.CHUNK_TEXELS texels each, seeded by
  their index), so the result is the local bake's bit for bit whatever the worker count or the
  task size (tests/test_cluster.py);
- a task is pure: when a worker dies, the scheduler reruns its tasks elsewhere; a lost
  scheduler ends the bake with one line, and the next bake resumes from the checkpoint of the
  last finished pass, as an interrupted local bake does.

dask is imported here only: a local bake does not pay for it.
"""

from __future__ import annotations

import os
import pickle
import time
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from baker import forkserver, integrate, servers
from baker.errors import DirlightError

CONNECT_TIMEOUT = servers.CONNECT_TIMEOUT  # to reach the scheduler, and to give up on one lost mid-bake
START_METHOD = forkserver.START_METHOD  # how a local cluster starts its workers (baker/forkserver.py)
LOCAL_QUIET = servers.LOCAL_QUIET
LocalServers = servers.LocalServers
TASKS_PER_THREAD = 4  # tasks per worker thread and pass: enough to balance, few enough to be cheap
RESUBMITS = 3  # a pass's tasks sent again after a worker died with their shared data (DaskPool._run)
TASK_HOOK = None  # tests: called with (pool, task index) as each task's result arrives
_CACHE: dict[str, integrate.Work] = {}  # on a worker: the plugin's Work per bake key


def parse_spec(spec: str) -> tuple[str, int | None]:
    """'local' | 'local:N' | a scheduler address | a scheduler file -> (address or 'local', N)."""
    s = spec.strip()
    if forkserver.is_local(s):
        n = s.partition(":")[2]
        if n and not (n.isdigit() and 1 <= int(n) <= 256):
            raise DirlightError(f"--dask local:N needs N in [1, 256], got '{n}'")
        return "local", int(n) if n else None
    if not s:
        raise DirlightError("--dask needs a scheduler address (tcp://host:port), a scheduler file, or local[:N]")
    return s, None


def _bake_plugin_class():
    from distributed import WorkerPlugin

    class BakePlugin(WorkerPlugin):
        """Holds one bake's Work on a worker, its embree scene built at setup (once per worker and bake)."""

        def __init__(self, key: str, payload: bytes):
            self.key = key
            self.payload = payload
            self.name = f"dirlight-bake-{key[:16]}"

        def setup(self, worker) -> None:
            from baker import cluster  # the module's cache, not this (pickled by value) class's globals

            work = pickle.loads(self.payload)
            work.get_tracer()
            cluster._CACHE[self.key] = work

        def teardown(self, worker) -> None:
            from baker import cluster

            cluster._CACHE.pop(self.key, None)

    return BakePlugin


def bake_tracer():
    """On a worker: the tracer of the bake in progress (the probes trace the same triangles)."""
    for work in _CACHE.values():
        return work.get_tracer()
    return None


def _work_payload(work: integrate.Work) -> bytes:
    """The Work without its process-local parts (the embree scene, lazily derived caches)."""
    return pickle.dumps(replace(work, tracer=None, _near=None, _push=None, _axes=None), protocol=5)


def _pass_task(key: str, kind: str, pass_index: int, chunks: list[tuple[int, int, int]], exitant) -> dict:
    """On a worker: one task of a pass, a run of seed chunks (chunk index, start, stop) -> the
    per-texel Result fields over [first start, last stop), the rays cast and the seconds."""
    from distributed import get_worker

    t0, c0 = time.perf_counter(), time.thread_time()
    work = _CACHE.get(key)
    if work is None:
        raise RuntimeError(f"worker holds no bake {key[:16]} (its plugin did not run)")
    tr = work.get_tracer()
    before = tr.rays_cast
    parts: dict[str, list[np.ndarray]] = {}
    for c, s, e in chunks:
        sl = slice(s, e)
        if kind == "direct":
            res = integrate.direct(work, sl, c)
        else:
            res = integrate.gather(work, sl, c, pass_index, exitant)
        for name in RESULT_FIELDS:
            value = getattr(res, name)
            if value is not None:
                parts.setdefault(name, []).append(np.asarray(value, np.float32).reshape(e - s, -1))
    fields = {name: np.concatenate(v) for name, v in parts.items()}
    return {"start": chunks[0][1], "stop": chunks[-1][2], "fields": fields, "rays": tr.rays_cast - before,
            "seconds": time.perf_counter() - t0, "cpu_seconds": time.thread_time() - c0, "worker": get_worker().address}


RESULT_FIELDS = ("sh", "irradiance", "backface", "sun_sh", "sun_e", "sun_sub", "sun_t")


def _map_task(fn, shared, task):
    """On a worker: fn(shared, task) for DaskPool.map, timed."""
    t0 = time.perf_counter()
    return fn(shared, task), time.perf_counter() - t0


@dataclass
class PassProfile:
    """What one pass cost on the cluster: for docs/scale.md's paper estimate at more workers."""

    kind: str
    tasks: int
    seconds: float = 0.0  # wall, scatter to last result
    task_seconds: list[float] = field(default_factory=list)
    bytes_to_workers: int = 0  # the broadcast bounce map x workers, + the task arguments
    bytes_from_workers: int = 0  # the tasks' results
    workers_lost: int = 0

    def summary(self) -> dict:
        t = np.asarray(self.task_seconds) if self.task_seconds else np.zeros(1)
        return {"kind": self.kind, "tasks": self.tasks, "seconds": round(self.seconds, 3),
                "task_seconds_median": round(float(np.median(t)), 4), "task_seconds_max": round(float(t.max()), 4),
                "task_seconds_sum": round(float(t.sum()), 3), "bytes_to_workers": int(self.bytes_to_workers),
                "bytes_from_workers": int(self.bytes_from_workers), "workers_lost": self.workers_lost}


class DaskPool:
    """baker.bake.Workers' interface (run_pass, close) on a Dask cluster, and map() for the probes
    and the prop volumes."""

    def __init__(self, spec: str, log=print):
        """Connect to the cluster `spec` names (parse_spec), or start a local one."""
        from baker.bake import CHUNK_TEXELS

        address, n_local = parse_spec(spec)
        self.where = "a local cluster" if address == "local" else address
        self.log = log
        self.chunk_texels = CHUNK_TEXELS
        self.chunks_per_task = None
        self.profiles: list[PassProfile] = []
        self.cluster = None
        self.client = None
        self.plugin = None
        self.payload_bytes = 0
        self.setup_seconds = 0.0
        try:
            self.client = self._connect(address, n_local)
            self.threads = max(1, sum(self.client.nthreads().values()))
            self.workers = len(self.client.nthreads())
        except BaseException:
            self.close()
            raise

    def attach(self, work: integrate.Work, size: tuple[int, int], key: str) -> DaskPool:
        """Send the bake's Work to every worker (a plugin: now, and to any worker that joins later),
        which builds its embree scene from it; returns self."""
        self.key, self.n, self.size = key, len(work.texels), size
        payload = _work_payload(work)
        self.payload_bytes = len(payload)
        t = time.perf_counter()
        self.plugin = _bake_plugin_class()(key, payload)
        try:
            self.client.register_plugin(self.plugin)
        except Exception as e:  # the scheduler gone, or the plugin failed on the workers
            raise DirlightError(f"the Dask cluster failed while it took the bake's Work ({type(e).__name__}: "
                                f"{_first_line(e)}); nothing was baked yet") from None
        self.setup_seconds = time.perf_counter() - t
        link = getattr(self.client, "dashboard_link", None) or "none"
        self.log(f"dask: {self.where}, {self.workers} workers, {self.threads} threads; Work {self.payload_bytes / 2**20:.1f} "
                 f"MiB per worker, set up in {self.setup_seconds:.1f} s; dashboard {link}")
        return self

    _silence = staticmethod(servers.silence)

    def _connect(self, address: str, n_local: int | None):
        import dask
        from distributed import Client

        self._silence()  # after distributed's import, which sets its loggers' levels

        # process-wide while the pool lives (restored by close); a local cluster's servers get the same
        # (a remote cluster keeps its own)
        settings = servers.config()
        self._config = dask.config.set({**settings, "distributed.comm.timeouts.connect": CONNECT_TIMEOUT})
        if address == "local":
            forkserver.start()
            n = n_local or min(2, os.cpu_count() or 1)
            self.cluster = LocalServers(n, settings, START_METHOD)
            # the results straight from the workers, not relayed by the scheduler (a remote cluster's
            # client may not reach its workers: it keeps distributed's default)
            client = Client(self.cluster.address, timeout=CONNECT_TIMEOUT, direct_to_workers=True)
            client.wait_for_workers(n, timeout=60)
            return client
        try:
            if Path(address).is_file():
                return Client(scheduler_file=address, timeout=CONNECT_TIMEOUT)
            return Client(address, timeout=CONNECT_TIMEOUT)
        except (OSError, ValueError, TypeError) as e:
            raise DirlightError(f"cannot reach the Dask scheduler at {address} ({e})") from None

    def _tasks(self) -> list[list[tuple[int, int, int]]]:
        """The pass's seed chunks grouped into tasks: TASKS_PER_THREAD per thread, at least one chunk each."""
        n, c = self.n, self.chunk_texels
        chunks = [(i, s, min(s + c, n)) for i, s in enumerate(range(0, n, c))]
        per = self.chunks_per_task or max(1, -(-len(chunks) // (TASKS_PER_THREAD * self.threads)))
        return [chunks[i:i + per] for i in range(0, len(chunks), per)]

    def run_pass(self, kind: str, pass_index: int, exitant: np.ndarray | None, progress) -> tuple[integrate.Result, int]:
        """One pass over all texels on the cluster -> the Result (as Workers.run_pass) and the rays."""

        t0 = time.perf_counter()
        groups = self._tasks()
        prof = PassProfile(kind=kind, tasks=len(groups))
        tag = f"{kind}{pass_index}-{self.key[:8]}"

        def submit(indices):
            arg = None
            if exitant is not None:
                arg = self.client.scatter(np.ascontiguousarray(exitant, np.float32), broadcast=True, hash=False)
                prof.bytes_to_workers += exitant.nbytes * self.workers
            futures = {}
            for i in indices:
                f = self.client.submit(_pass_task, self.key, kind, pass_index, groups[i], arg, pure=False,
                                       key=f"dirlight-{tag}-{i}-{time.monotonic_ns()}")
                futures[f] = i
                prof.bytes_to_workers += 64 + 24 * len(groups[i])
            return futures, [arg] if arg is not None else []

        try:  # every call to the scheduler inside: it may be gone between two passes, or during one
            workers_before = set(self.client.nthreads())
            out = self._zeros()
            rays = 0
            for i, r in self._run(submit, len(groups)):  # results fetched in the background
                sl = slice(r["start"], r["stop"])
                for name, v in r["fields"].items():
                    out[name][sl] = v.reshape(out[name][sl].shape)
                    prof.bytes_from_workers += v.nbytes
                rays += r["rays"]
                prof.task_seconds.append(r["seconds"])
                progress.update(len(groups[i]))
                if TASK_HOOK is not None:
                    TASK_HOOK(self, i)
            prof.workers_lost = len(workers_before - set(self.client.nthreads()))
        except DirlightError:
            raise
        except Exception as e:  # the scheduler gone, or a task failed on every worker it tried
            raise self._lost(kind, pass_index, e) from None
        prof.seconds = time.perf_counter() - t0
        self.profiles.append(prof)
        return integrate.Result(**out), rays

    def _run(self, submit, n: int):
        """(task index, result) once for each of n tasks, as they finish. submit(indices) sends those
        tasks -> ({future: index}, [the futures of the data they share]). When a worker dies with the
        only copy of that data (one worker: local:1, or every worker at once), the scheduler cancels
        the tasks that need it; the tasks left are then sent again with the data, RESUBMITS times at
        most. A task that merely ran on the dead worker is rerun by the scheduler itself."""
        left = set(range(n))
        for attempt in range(RESUBMITS + 1):
            futures, shared = submit(sorted(left))
            try:
                for f, r in self._completed(futures):
                    left.discard(futures[f])
                    f.release()
                    yield futures[f], r
                return
            except _DataLost as e:
                if attempt == RESUBMITS:
                    raise ConnectionError(f"{e}, {RESUBMITS + 1} times") from None
                self.client.wait_for_workers(1, timeout=60)
            finally:
                for f in [*futures, *shared]:
                    f.release()

    def _completed(self, futures):
        """(future, result) as each finishes, like distributed's as_completed(futures, with_results=True),
        but ended when the scheduler is lost: once the client gives up on it (status "closed", its
        futures cancelled) that iterator can wait for ever for results it will never fetch (the
        lost-scheduler test hung in 1 run of 6). A task cancelled while the client still runs has
        lost its data with a worker: _DataLost."""
        from distributed import as_completed

        def gone(how: str) -> Exception:
            if self.client.status == "running":
                return _DataLost(f"a worker died with the pass's shared data ({how})")
            return ConnectionError(f"the scheduler is gone ({how}, client {self.client.status})")

        pending = set(futures)
        ac = as_completed(pending, with_results=True)
        while not ac.is_empty():
            batch = ac.next_batch(block=False)
            if not batch:
                if self.client.status == "closed":
                    raise ConnectionError("the scheduler is gone (client closed)")
                if any(f.cancelled() for f in pending):
                    raise gone("a task cancelled")
                with ac.thread_condition:  # woken by the next result (it notifies under this lock)
                    if not ac.has_ready():
                        ac.thread_condition.wait(0.1)
            for f, r in batch:
                if f.cancelled():  # as_completed hands a cancelled future's FutureCancelledError as its result
                    raise gone("a task cancelled")
                pending.discard(f)
                yield f, r

    def _lost(self, kind: str, pass_index: int, e: Exception) -> DirlightError:
        what = "the direct pass" if kind == "direct" else f"bounce pass {pass_index}"
        return DirlightError(f"the Dask cluster failed during {what} ({type(e).__name__}: {_first_line(e)}); "
                             "run the bake again to resume from the last finished pass")

    def _zeros(self) -> dict[str, np.ndarray]:
        from baker import sunmask

        n = self.n
        return {"sh": np.zeros((n, 9, 3), np.float32), "irradiance": np.zeros((n, 3), np.float32),
                "backface": np.zeros(n, np.float32), "sun_sh": np.zeros((n, 9, 3), np.float32),
                "sun_e": np.zeros((n, 3), np.float32), "sun_sub": np.zeros((n, sunmask.SUBDIV ** 2), np.float32),
                "sun_t": np.zeros(n, np.float32)}

    def map(self, fn, shared, tasks: list, progress=None, what: str = "tasks"):
        """fn(shared, task) for every task on the cluster, shared sent once per worker
        (broadcast); yields the results as they finish (any order), progress(result) per result."""

        t0 = time.perf_counter()
        prof = PassProfile(kind=what, tasks=len(tasks))

        def submit(indices):
            s = self.client.scatter([shared], broadcast=True, hash=False)[0]  # a tuple would scatter its items
            prof.bytes_to_workers += _nbytes(shared) * self.workers
            return {self.client.submit(_map_task, fn, s, tasks[i], pure=False,
                                       key=f"dirlight-{what}-{i}-{time.monotonic_ns()}"): i for i in indices}, [s]

        try:
            for _, (result, sec) in self._run(submit, len(tasks)):
                prof.task_seconds.append(sec)
                prof.bytes_from_workers += _nbytes(result)
                yield result
        except DirlightError:
            raise
        except Exception as e:
            raise DirlightError(f"the Dask cluster failed during the {what} ({type(e).__name__}: {_first_line(e)}); "
                                "run the bake again (the lightmap passes resume from their checkpoint)") from None
        prof.seconds = time.perf_counter() - t0
        self.profiles.append(prof)

    def stats(self) -> dict:
        return {"workers": self.workers, "threads": self.threads, "payload_bytes": self.payload_bytes,
                "setup_seconds": round(self.setup_seconds, 3), "passes": [p.summary() for p in self.profiles]}

    def close(self) -> None:
        client, cluster = self.client, self.cluster
        self.client = self.cluster = None
        try:
            if client is not None:
                if cluster is None and getattr(self, "plugin", None) is not None:  # someone else's cluster
                    try:  # free our Work on its workers
                        client.unregister_worker_plugin(self.plugin.name)
                    except Exception:
                        pass
                client.close(timeout=10)
        finally:
            if cluster is not None:
                cluster.close(timeout=10)
            if getattr(self, "_config", None) is not None:
                self._config.__exit__(None, None, None)
                self._config = None

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


class Connecting:
    """A DaskPool being made on a thread (bake() builds the atlas meanwhile: a local cluster's
    processes and its dashboard take ~2 s to start); closes the pool on exit."""

    def __init__(self, spec: str, log=print):
        from concurrent.futures import ThreadPoolExecutor

        address, _ = parse_spec(spec)  # a bad spec fails here, before any work
        if address == "local":  # forked now, from this thread alone: both start beside the atlas build
            servers.start_scheduler()  # a no-op if the CLI started it
            forkserver.start()
        self._executor = ThreadPoolExecutor(1, thread_name_prefix="dirlight-dask")
        self._future = self._executor.submit(DaskPool, spec, log)

    def pool(self, work: integrate.Work, size: tuple[int, int], key: str) -> DaskPool:
        return self._future.result().attach(work, size, key)

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self._executor.shutdown(wait=True)
        try:
            pool = self._future.result()
        except BaseException:  # it never connected: the error, if the bake got that far, was raised by pool()
            return
        pool.close()


class _DataLost(Exception):
    """A pass's tasks cancelled while the scheduler runs: the data they share died with a worker."""


def _first_line(e: Exception) -> str:
    lines = str(e).strip().splitlines()
    return lines[0][:160] if lines else ""


def _nbytes(x) -> int:
    """Rough payload size: the arrays in x (nested tuples, lists, dicts, dataclasses)."""
    if isinstance(x, np.ndarray):
        return x.nbytes
    if isinstance(x, (tuple, list)):
        return sum(_nbytes(v) for v in x)
    if isinstance(x, dict):
        return sum(_nbytes(v) for v in x.values())
    if hasattr(x, "__dataclass_fields__"):
        return sum(_nbytes(getattr(x, k)) for k in x.__dataclass_fields__)
    return 0
