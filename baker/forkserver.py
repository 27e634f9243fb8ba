"""The forkserver a local Dask cluster forks its workers from (baker.cluster, baker.servers). It is
multiprocessing's own forkserver, started as a fork of the bake's process where that is safe
(_fork_server), so it begins with the modules the bake has loaded (numpy, numba, embreex, the
baker's) and imports only what is missing (distributed, the warm kernels: ~0.9 s of one core,
against ~1.6 s for a fresh interpreter). Only the standard library is imported here."""

from __future__ import annotations

# How a local cluster starts its workers. Not "fork": a worker forked from the client copies its
# threads' state but not its threads, and distributed's offload executor (a module-level pool of one
# thread that deserialises large messages) then believes its thread exists and never runs a job: the
# second local cluster in one process, or a worker a nanny restarts, hung on the bake's Work (> 10 MiB)
# for ever (daskbench, the courtyard's second cluster). Not "spawn": each worker would import numpy,
# numba and embreex again (~1.5 s). "forkserver": one clean process, started once per client process
# with PRELOAD imported, forks every worker (the server itself forked from the bake's process when no
# other Python thread runs in it yet, so none of distributed's threads can be half copied).
START_METHOD = "forkserver"
PRELOAD = ("distributed", "numpy", "numba", "embreex", "baker.cluster", "baker.integrate",
           "baker.tracer", "baker.probes", "baker.props", "baker.sunmask", "baker.kernelwarm")


def is_local(spec: str | None) -> bool:
    """Whether a --dask spec names a local cluster ('local' or 'local:N')."""
    s = (spec or "").strip()
    return s == "local" or s.startswith("local:")


def start() -> None:
    """Start the forkserver with PRELOAD now (no effect once it runs), so its imports run beside
    whatever this process does next. distributed's own preload list, set on its first
    get_mp_context(), then comes too late to replace ours."""
    import multiprocessing
    from multiprocessing import forkserver

    if START_METHOD == "forkserver":
        multiprocessing.get_context("forkserver").set_forkserver_preload(list(PRELOAD))
        if not _fork_server():
            forkserver.ensure_running()


def forkable() -> bool:
    """Whether this process may fork a server: POSIX, and no Python thread but this one (so no lock
    is held across the fork; distributed's offload thread, once a client has used it, is one)."""
    import os
    import threading

    return os.name == "posix" and threading.active_count() == 1


def _fork_server() -> bool:
    """Start multiprocessing's forkserver as a fork of this process instead of a fresh interpreter,
    when this process has no other Python thread (then no lock is held across the fork): it starts
    with every module this process has imported, so PRELOAD costs it only what is missing. It keeps
    none of this process's open files but its own sockets and the standard streams. False when
    one runs already or this process has threads (then the caller starts a fresh interpreter)."""
    import os
    import socket
    from multiprocessing import connection, forkserver, resource_tracker, util

    server = forkserver._forkserver
    if not forkable():
        return False
    with server._lock:
        if server._forkserver_pid is not None:
            return False
        resource_tracker.ensure_running()
        listener = socket.socket(socket.AF_UNIX)
        address = connection.arbitrary_address("AF_UNIX")
        listener.bind(address)
        if not util.is_abstract_socket_namespace(address):
            os.chmod(address, 0o600)
        listener.listen()
        alive_r, alive_w = os.pipe()
        keep = {0, 1, 2, listener.fileno(), alive_r}
        pid = os.fork()
        if pid == 0:  # the server: none of this process's files but its own and the standard streams
            code = 1
            try:
                os.close(alive_w)
                for fd in _open_fds():
                    if fd not in keep:
                        try:
                            os.close(fd)
                        except OSError:
                            pass
                forkserver.main(listener.fileno(), alive_r, list(PRELOAD))
                code = 0
            except SystemExit as e:
                code = e.code if isinstance(e.code, int) else 0
            finally:
                os._exit(code)
        os.close(alive_r)
        listener.close()
        server._forkserver_address = address
        server._forkserver_alive_fd = alive_w
        server._forkserver_pid = pid
        return True


def _open_fds() -> list[int]:
    import os

    try:
        return [int(f) for f in os.listdir("/proc/self/fd")]
    except OSError:
        return list(range(3, 256))
