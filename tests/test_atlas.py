"""The xatlas wrapper: charts every mesh, and never frees an atlas while one of xatlas's worker
threads is between its wake-up check and its sleep (xatlas 0.0.11 loses that wakeup and its
destructor joins for ever; baker/atlas.py)."""

from __future__ import annotations

import subprocess
import sys
import textwrap

import numpy as np
import pytest

from baker import atlas, forking


def _box_mesh():
    import trimesh

    from baker.scene import Mesh

    m = trimesh.creation.box((1.0, 1.0, 1.0))
    v = np.asarray(m.vertices, np.float32)[np.asarray(m.faces).ravel()]
    n = np.repeat(np.asarray(m.face_normals, np.float32), 3, axis=0)
    return Mesh(name="box", positions=v, normals=n, indices=np.arange(len(v), dtype=np.int32).reshape(-1, 3),
                material=0)


def test_the_atlas_covers_every_mesh_and_its_workers_are_found_asleep():
    import xatlas

    before = forking.threads()
    a = xatlas.Atlas()
    workers = forking.threads() - before
    assert len(workers) >= 1  # xatlas starts max(1, hardware_concurrency - 1) workers
    assert forking.settle(workers, atlas.SETTLE_TIMEOUT)
    assert all(forking.asleep(t) for t in workers)
    del a
    charts, (w, h) = atlas.build_atlas([_box_mesh(), _box_mesh()], 8.0)
    assert len(charts) == 2 and 0 < w <= atlas.MAX_SIZE and 0 < h <= atlas.MAX_SIZE
    uv = np.concatenate([c.uv1 for c in charts])
    assert uv.min() >= 0 and uv.max() <= 1


@pytest.mark.slow
def test_many_atlases_in_a_row_never_hang():
    """A regression guard for the lost wakeup: 400 atlases back to back in a child process that
    must finish within its timeout (it took ~3 s here)."""
    code = textwrap.dedent("""
        import sys
        sys.path.insert(0, %r)
        from test_atlas import _box_mesh
        from baker.atlas import _xatlas_here  # in this process: the shutdown race is in-process
        mesh = _box_mesh()
        for _ in range(400):
            _xatlas_here([mesh], 8.0)
        print("done")
    """) % str(__import__("pathlib").Path(__file__).parent)
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0 and "done" in out.stdout, out.stderr


def test_the_child_process_atlas_equals_the_in_process_one():
    """xatlas runs in a child interpreter (baker/atlas.py _xatlas): the same charts and size as
    in this process."""
    meshes = [_box_mesh(), _box_mesh()]
    here, size_here = atlas._xatlas_here(meshes, 8.0)
    child, size_child = atlas._xatlas_isolated(meshes, 8.0)
    assert size_here == size_child
    for a, b in zip(here, child, strict=True):
        assert np.array_equal(a.vmap, b.vmap) and np.array_equal(a.indices, b.indices) and np.array_equal(a.uv1, b.uv1)


def test_workers_that_never_settle_keep_their_atlas_unfreed(monkeypatch, capsys):
    """When xatlas's workers do not fall asleep within SETTLE_TIMEOUT, the atlas is not freed
    (freeing it then is the hang the timeout guards against): it stays referenced, with one note."""
    monkeypatch.setattr(forking, "settle", lambda tids=None, timeout=None: False)
    before = len(atlas._UNFREED)  # the module's own list: the atlas stays unfreed until the process ends
    charts, _ = atlas._xatlas_here([_box_mesh()], 8.0)
    assert len(charts) == 1 and len(atlas._UNFREED) == before + 1
    assert type(atlas._UNFREED[-1]).__name__ == "Atlas"
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("dirlight: note: xatlas's workers did not settle")


def test_a_process_forked_beside_the_xatlas_child_does_not_hang_the_atlas(monkeypatch):
    """A local Dask cluster forks its workers on a thread while the atlas is built: a process forked
    then inherits every descriptor the parent holds at that moment. Here one is forked at the worst
    moment (the child's stdin/stdout already set up, as Popen execs it) and holds them for 120 s;
    the atlas must come back while it still holds them (with pipes the child waited for its input's
    end, and the parent for its output's, until the holder exited)."""
    import os
    import signal
    import time

    holders = []
    real = subprocess.Popen._execute_child

    def fork_then_exec(self, *a, **k):
        pid = os.fork()
        if pid == 0:  # the holder: every descriptor of the parent, open, for 120 s
            time.sleep(120)
            os._exit(0)
        holders.append(pid)
        return real(self, *a, **k)

    monkeypatch.setattr(subprocess.Popen, "_execute_child", fork_then_exec)
    try:
        charts, (w, h) = atlas._xatlas_isolated([_box_mesh()], 8.0)
        assert holders, "the child was not started through Popen"
        assert os.waitpid(holders[0], os.WNOHANG) == (0, 0)  # still holding: the atlas did not wait for it
        assert len(charts) == 1 and w > 0 and h > 0
    finally:
        for pid in holders:
            try:
                os.kill(pid, signal.SIGKILL)
                os.waitpid(pid, 0)
            except (ProcessLookupError, ChildProcessError):  # already exited and reaped
                pass
