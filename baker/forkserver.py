"""The forkserver a local Dask cluster forks its workers from (baker.cluster), startable before
the rest of the baker is imported: it imports only the standard library, so `dirlight bake --dask
local` can start the server's imports (~1.2 s of one core) while its own process is still
importing numpy and loading the scene on the other core."""

from __future__ import annotations

# How a local cluster starts its workers. Not "fork": a worker forked from the client copies its
# threads' state but not its threads, and distributed's offload executor (a module-level pool of one
# thread that deserialises large messages) then believes its thread exists and never runs a job: the
# second local cluster in one process, or a worker a nanny restarts, hung on the bake's Work (> 10 MiB)
# for ever (daskbench, the courtyard's second cluster). Not "spawn": each worker would import numpy,
# numba and embreex again (~1.5 s). "forkserver": one clean process, started once per client process
# with PRELOAD imported, forks every worker.
START_METHOD = "forkserver"
PRELOAD = ("distributed", "numpy", "numba", "embreex", "baker.cluster", "baker.integrate",
           "baker.tracer", "baker.probes", "baker.props", "baker.sunmask", "baker.kernelwarm")


def is_local(spec: str | None) -> bool:
    """Whether a --dask spec names a local cluster ('local' or 'local:N')."""
    s = (spec or "").strip()
    return s == "local" or s.startswith("local:")


def start() -> None:
    """Start the forkserver with PRELOAD now (no effect once it runs), so its imports run beside
    whatever this process does next instead of after the scheduler's start. distributed's own
    preload list, set on its first get_mp_context(), then comes too late to replace ours."""
    import multiprocessing
    from multiprocessing import forkserver

    if START_METHOD == "forkserver":
        multiprocessing.get_context("forkserver").set_forkserver_preload(list(PRELOAD))
        forkserver.ensure_running()
