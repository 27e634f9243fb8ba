"""baker/forkserver.py: which --dask specs start the local forkserver early, and that starting it
again (the CLI, then the bake's Connecting) reuses the one server."""

from multiprocessing import forkserver as mp_forkserver

from baker import forkserver


def test_is_local():
    assert forkserver.is_local("local") and forkserver.is_local("local:4") and forkserver.is_local(" local:1 ")
    for spec in (None, "", "tcp://127.0.0.1:8786", "scheduler.json", "localhost:8786"):
        assert not forkserver.is_local(spec), spec


def test_start_is_idempotent():
    forkserver.start()
    pid = mp_forkserver._forkserver._forkserver_pid
    assert pid is not None
    forkserver.start()
    assert mp_forkserver._forkserver._forkserver_pid == pid
    assert list(mp_forkserver._forkserver._preload_modules) == list(forkserver.PRELOAD)
