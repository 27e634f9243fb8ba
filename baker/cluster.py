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

A local cluster (`local[:N]`) is distributed's own LocalCluster: the scheduler in the bake's
process, N nannies there too, each nanny's worker a process of its own (one thread), restarted by
its nanny when it dies.

distributed is imported inside the functions only: a bake without --dask does not import it, and
runs where it is not installed (the `cluster` extra: pip install 'dirlight[cluster]').
"""

from __future__ import annotations

import importlib.util
import os
import pickle
import time
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from baker import integrate
from baker.errors import DirlightError

CONNECT_TIMEOUT = os.environ.get("DIRLIGHT_DASK_TIMEOUT", "20s")  # to reach the scheduler, and to give up on one lost mid-bake
TASKS_PER_THREAD = 4  # tasks per worker thread and pass: enough to balance, few enough to be cheap
RESUBMITS = 3  # a pass's tasks sent again after a worker died with their shared data (DaskPool._run)
MISSING = "--dask needs the package distributed: pip install 'dirlight[cluster]'"
# dask settings of the bake's client, and of a local cluster's scheduler and workers (a LocalCluster's
# nannies hand the client process's dask config to the workers they start); a remote cluster keeps its own
LOCAL_CONFIG = {
    # the workers' statistical profiler samples the task thread every 10 ms under the GIL (docs/design.md §1.3)
    "distributed.worker.profile.enabled": False,
    # the servers poll less while idle: distributed's defaults (20 ms event-loop tick, 100 ms memory
    # monitor, 500 ms system monitor) cost a share of the two cores through the bake
    "distributed.admin.tick.interval": "1s", "distributed.worker.memory.monitor-interval": "500ms",
    "distributed.admin.system-monitor.interval": "5s",
    # the scheduler queues a pass's tasks and hands them out as workers free up: nothing to steal
    "distributed.scheduler.work-stealing": False,
    # its ReduceReplicas policy (every 2 s) drops the broadcast copies of a pass's shared data on workers
    # that hold no task for them yet, and their tasks then fetch the data again from another worker
    "distributed.scheduler.active-memory-manager.start": False,
    # distributed's nannies start their workers with MALLOC_TRIM_THRESHOLD_=65536, which fixes glibc's
    # mmap threshold at 128 KiB: every temporary array of a chunk is then mmapped and faulted in afresh
    # (docs/design.md §1.3); None unsets it (distributed's documented way to drop a variable)
    "distributed.nanny.pre-spawn-environ.MALLOC_TRIM_THRESHOLD_": None,
}
LOCAL_PRELOAD = ["baker.kernelwarm"]  # each local worker loads the compiled gather kernels as it starts
_CACHE: dict[str, integrate.Work] = {}  # on a worker: the plugin's Work per bake key


def is_local(spec: str | None) -> bool:
    """Whether a --dask spec names a local cluster ('local' or 'local:N')."""
    s = (spec or "").strip()
    return s == "local" or s.startswith("local:")


def require_distributed() -> None:
    """Raise the one-line DirlightError naming the `cluster` extra when distributed is not importable
    (found without importing it: this runs before the bake's work, the import beside it)."""
    try:
        found = importlib.util.find_spec("distributed") is not None
    except (ImportError, ValueError):  # a parent package that fails, or a module without a spec
        found = False
    if not found:
        raise DirlightError(MISSING)


def parse_spec(spec: str) -> tuple[str, int | None]:
    """'local' | 'local:N' | a scheduler address | a scheduler file -> (address or 'local', N)."""
    s = spec.strip()
    if is_local(s):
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
    """What one pass cost on the cluster: for the paper estimate at more workers (lab/daskbench.py)."""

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

    bake_tracer = staticmethod(bake_tracer)  # for the probes' tasks: baker.probes does not import this module

    def __init__(self, spec: str, log=print):
        """Connect to the cluster `spec` names (parse_spec), or start a local one."""
        address, n_local = parse_spec(spec)
        self.where = "a local cluster" if address == "local" else address
        self.log = log
        self.chunk_texels = 0  # set by attach
        self.chunks_per_task = None
        self.profiles: list[PassProfile] = []
        self.cluster = None
        self.client = None
        self.plugin = None
        self._config = None
        self.payload_bytes = 0
        self.setup_seconds = 0.0
        try:
            self.client = self._connect(address, n_local)
            self.threads = max(1, sum(self.client.nthreads().values()))
            self.workers = len(self.client.nthreads())
        except BaseException:
            self.close()
            raise

    def attach(self, work: integrate.Work, size: tuple[int, int], key: str, chunk_texels: int) -> DaskPool:
        """Send the bake's Work to every worker (a plugin: now, and to any worker that joins later),
        which builds its embree scene from it; the passes' tasks are runs of seed chunks of
        chunk_texels texels (baker.bake.CHUNK_TEXELS); returns self."""
        self.key, self.n, self.size, self.chunk_texels = key, len(work.texels), size, chunk_texels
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

    @staticmethod
    def _silence() -> None:
        """distributed's and tornado's loggers quiet: a failure reaches the user as one DirlightError
        (and a lost worker as a "dask:" line of the bake's log, run_pass)."""
        import logging

        for name in ("distributed", "distributed.nanny", "distributed.worker", "distributed.scheduler",
                     "distributed.core", "distributed.comm", "distributed.client",
                     "tornado", "tornado.application"):  # its "Exception in callback" when a lost scheduler resets the socket
            logging.getLogger(name).setLevel(logging.CRITICAL)

    def _connect(self, address: str, n_local: int | None):
        try:
            import dask
            from distributed import Client
        except ImportError as e:
            raise DirlightError(f"{MISSING} ({_first_line(e)})") from None

        self._silence()  # after distributed's import, which sets its loggers' levels
        # process-wide while the pool lives (restored by close); a local cluster's workers get the same
        self._config = dask.config.set({**LOCAL_CONFIG, "distributed.comm.timeouts.connect": CONNECT_TIMEOUT})
        if address == "local":
            n = n_local or min(2, os.cpu_count() or 1)
            try:
                self.cluster = _local_cluster(n)
                # the results straight from the workers, not relayed by the scheduler (a remote cluster's
                # client may not reach its workers: it keeps distributed's default)
                self.client = Client(self.cluster, timeout=CONNECT_TIMEOUT, direct_to_workers=True)  # closed by close()
                self.client.wait_for_workers(n, timeout=60)
            except Exception as e:  # a worker that cannot start (its preload failed, no free port, ...)
                raise DirlightError(f"the local Dask cluster did not start ({type(e).__name__}: {_first_line(e)})") from e
            return self.client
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
            prof.workers_lost = len(workers_before - set(self.client.nthreads()))
            if prof.workers_lost:
                self.log(f"dask: {prof.workers_lost} worker(s) lost during {_what(kind, pass_index)}; "
                         "their tasks ran again")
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
                self.log(f"dask: {e}; the {len(left)} tasks left sent again with the data ({attempt + 1} of {RESUBMITS})")
                self.client.wait_for_workers(1, timeout=60)  # raises TimeoutError: the pass then fails with one line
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
        return DirlightError(f"the Dask cluster failed during {_what(kind, pass_index)} ({type(e).__name__}: {_first_line(e)}); "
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
        """Close the client, and the local cluster if this pool started one; on someone else's cluster,
        free the bake's Work on its workers first (a failure to is logged: the workers keep ~10-20 MiB
        until they restart)."""
        client, cluster = self.client, self.cluster
        self.client = self.cluster = None
        try:
            if client is not None:
                if cluster is None and self.plugin is not None:
                    try:
                        client.unregister_worker_plugin(self.plugin.name)
                    except Exception as e:  # the scheduler gone: nothing of ours left to free there
                        self.log(f"dask: the bake's Work stays on the workers ({type(e).__name__}: {_first_line(e)})")
                client.close(timeout=10)
        finally:
            try:
                if cluster is not None:
                    cluster.close(timeout=10)
            finally:
                if self._config is not None:
                    self._config.__exit__(None, None, None)
                    self._config = None

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


def _local_cluster(n: int):
    """distributed's LocalCluster of n one-thread workers, each in a process of its own under a
    nanny (which starts it again if it dies), its scheduler in this process; the dashboard on a
    free port (bokeh's, where installed)."""
    import logging

    from distributed import LocalCluster

    return LocalCluster(n_workers=n, threads_per_worker=1, processes=True, host="127.0.0.1", scheduler_port=0,
                        dashboard_address=":0", silence_logs=logging.CRITICAL, preload=LOCAL_PRELOAD)


class Connecting:
    """A DaskPool being made on a thread (bake() builds the atlas meanwhile: a local cluster's
    processes and its dashboard take seconds to start); closes the pool on exit."""

    def __init__(self, spec: str, log=print):
        from concurrent.futures import ThreadPoolExecutor

        parse_spec(spec)  # a bad spec, or no distributed, fails here, before any work
        require_distributed()
        self.log = log
        self._taken = False
        self._executor = ThreadPoolExecutor(1, thread_name_prefix="dirlight-dask")
        self._future = self._executor.submit(DaskPool, spec, log)

    def pool(self, work: integrate.Work, size: tuple[int, int], key: str, chunk_texels: int) -> DaskPool:
        """The connected pool with the bake's Work attached (DaskPool.attach); raises its connection error."""
        self._taken = True
        return self._future.result().attach(work, size, key, chunk_texels)

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self._executor.shutdown(wait=True)
        error = self._future.exception()
        if error is None:
            self._future.result().close()
        elif not self._taken:  # the bake failed before it asked for the pool: its own error is the one raised
            self.log(f"dask: the cluster did not start either ({type(error).__name__}: {_first_line(error)})")


class _DataLost(Exception):
    """A pass's tasks cancelled while the scheduler runs: the data they share died with a worker."""


def _what(kind: str, pass_index: int) -> str:
    return "the direct pass" if kind == "direct" else f"bounce pass {pass_index}"


def _first_line(e: BaseException) -> str:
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
