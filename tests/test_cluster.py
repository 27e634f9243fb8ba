"""The bake on a Dask cluster (baker/cluster.py): the local bake bit for bit whatever the worker
count or task size, a worker killed mid-pass changes nothing, a lost scheduler is one line and the
next bake resumes from the last finished pass; without distributed, --dask is one line naming the
extra, and no baker module imports it (or the cluster module) where it need not."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from scenegen import box, quad, write_scene
from test_bad_input import _assert_same_bake

from baker import cluster
from baker.errors import DirlightError
from dirlight.cli import main

pytest.importorskip("distributed")

# a ground with three blocks under a sun and a sky: ~11k texels = 11 seed chunks of baker.bake.CHUNK_TEXELS,
# with shadows and bounced light between the blocks and the ground; cheap (16 samples)
TOML = ('[sky]\nradiance = [0.5, 0.6, 0.8]\n[sun]\ndirection = [0.3, 1.0, 0.2]\nirradiance = [2, 2, 2]\n'
        '[bake]\ntexel_density = {density}\nsamples = 16\nbounces = {bounces}\n'
        '[[camera]]\nname = "a"\nposition = [0, 3, 6]\ntarget = [0, 0, 0]\n')


def _scene(tmp_path: Path, bounces: int = 2, density: float = 12) -> Path:
    meshes = {"ground": quad([0, 0, 0], [8, 8], 1, "ground"),
              "block": box([0.5, 0.5, 0.3], [1, 1, 1], "block", color=(0.7, 0.3, 0.2)),
              "tower": box([-1.5, 1.0, -1.0], [0.8, 2, 0.8], "tower", color=(0.3, 0.6, 0.3)),
              "slab": box([1.5, 0.25, -1.5], [2, 0.5, 1], "slab", color=(0.8, 0.8, 0.8))}
    return write_scene(tmp_path / "scene", meshes, TOML.format(bounces=bounces, density=density))


@pytest.fixture(scope="module")
def local_bake(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("cluster")
    path = _scene(tmp)
    out = tmp / "local.bake"
    assert main(["bake", str(path), "--workers", "2", "--out", str(out)]) == 0
    return path, out


def test_spec_is_checked():
    assert cluster.parse_spec("local") == ("local", None)
    assert cluster.parse_spec("local:3") == ("local", 3)
    assert cluster.parse_spec("tcp://10.0.0.1:8786") == ("tcp://10.0.0.1:8786", None)
    for bad in ("local:0", "local:x", "local:-1", " "):
        with pytest.raises(DirlightError):
            cluster.parse_spec(bad)


def test_unreachable_scheduler_is_one_line(local_bake, capsys, monkeypatch, tmp_path):
    path, _ = local_bake
    monkeypatch.setattr(cluster, "CONNECT_TIMEOUT", "2s")
    code = main(["bake", str(path), "--dask", "tcp://127.0.0.1:9", "--out", str(tmp_path / "x.bake")])
    err = [line for line in capsys.readouterr().err.splitlines() if line.strip() and "texels" not in line]
    assert code == 2 and len(err) == 1 and "cannot reach the Dask scheduler" in err[0], err
    assert not (tmp_path / "x.bake").exists()


@pytest.mark.parametrize("spec,tasks_per_thread", [("local:2", cluster.TASKS_PER_THREAD), ("local:1", 1)])
def test_dask_bake_equals_the_local_bake(local_bake, tmp_path, monkeypatch, spec, tasks_per_thread):
    """Every EXR, the atlas and the probes: identical bytes on 2 workers with small tasks and on
    1 worker with one task per pass (seeds belong to chunks, not to tasks or workers)."""
    path, local = local_bake
    monkeypatch.setattr(cluster, "TASKS_PER_THREAD", tasks_per_thread)
    out = tmp_path / "dask.bake"
    assert main(["bake", str(path), "--dask", spec, "--out", str(out)]) == 0
    _assert_same_bake(local, out)
    import json

    stats = json.loads((out / "manifest.json").read_text())["stats"]["dask"]
    passes = [p for p in stats["passes"] if p["kind"] in ("direct", "gather")]
    assert len(passes) == 1 + 3  # direct + gather passes 0..2
    workers = int(spec.partition(":")[2])
    chunks = -(-json.loads((out / "manifest.json").read_text())["stats"]["texels"] // 1024)
    per = -(-chunks // (tasks_per_thread * workers))
    assert chunks >= 8 and all(p["tasks"] == -(-chunks // per) for p in passes)
    assert stats["workers"] == workers


@pytest.mark.parametrize("spec", ["local:2", "local:1"])
def test_a_worker_killed_mid_pass_changes_nothing(local_bake, tmp_path, monkeypatch, spec):
    """SIGKILL a worker process that holds a task of bounce pass 1, once the pass's first task has
    come back (DaskPool._completed wrapped to kill after a result): its tasks rerun on the other
    worker and on the one its nanny starts in its place (on local:1 the bake can finish only there,
    after the pass's tasks are sent again with the bounce map the dead worker held); the bake is
    the local one, bit for bit."""
    path, local = local_bake
    monkeypatch.setattr(cluster, "TASKS_PER_THREAD", 100)  # one seed chunk per task: ~11 tasks per pass
    killed, later = [], []

    def kill_one(pool, futures):
        prof_kinds = [p.kind for p in pool.profiles]
        if prof_kinds.count("gather") == 2 and not later:  # a pass later: the nanny's new worker joins
            pool.client.wait_for_workers(pool.workers, timeout=60)
            later.append(set(pool.client.nthreads()))
        if killed or prof_kinds.count("gather") != 1:  # in the second gather pass (the first is not in profiles yet)
            return
        # a worker with a task of this pass in hand (an idle one's death could go unseen until the pass is
        # over), looked for from the moment the pass's tasks are sent: its tasks take milliseconds, so by its
        # first result every task may be done
        deadline = time.monotonic() + 30
        busy = []
        while not busy and time.monotonic() < deadline:
            busy = sorted(w for w, keys in pool.client.processing().items() if any("-gather1-" in str(k) for k in keys))
            if not busy and all(f.done() for f in futures):
                return  # the pass ran out before a worker was seen with its tasks: the assertions below fail
            time.sleep(0.0005)
        if not busy:
            return
        victim = (busy[0], pool.client.run(os.getpid, workers=busy[:1])[busy[0]])
        os.kill(victim[1], signal.SIGKILL)
        killed.append(victim)
        deadline = time.monotonic() + 60  # the pass goes on once the scheduler has dropped the dead worker
        while victim[0] in pool.client.nthreads() and time.monotonic() < deadline:
            time.sleep(0.05)

    completed = cluster.DaskPool._completed

    def completed_then_kill(self, futures):  # the pool's own loop, a kill_one as it starts and after each result
        kill_one(self, futures)
        for item in completed(self, futures):
            yield item
            kill_one(self, futures)

    monkeypatch.setattr(cluster.DaskPool, "_completed", completed_then_kill)
    out = tmp_path / "killed.bake"
    assert main(["bake", str(path), "--dask", spec, "--out", str(out)]) == 0
    workers = int(spec.partition(":")[2])
    assert killed and len(later) == 1
    assert killed[0][0] not in later[0] and len(later[0]) == workers, (killed, later)  # a new worker in its place
    import json

    passes = json.loads((out / "manifest.json").read_text())["stats"]["dask"]["passes"]
    assert sum(p["workers_lost"] for p in passes) >= 1
    _assert_same_bake(local, out)


def test_the_probes_shared_work_moves_to_another_worker_after_a_task_traced_with_it():
    """A worker may have to fetch a pass's shared data from another (a remote scheduler's memory
    manager drops broadcast copies it sees no task for): the probes' ProbeWork, which a task has
    cached its embree scene on, must still pickle. It did not; the fetch failed and the tasks
    waited for ever (a courtyard bake hung in its SH probes)."""
    import numpy as np

    from baker import probes
    from baker.geometry import Triangles

    pos = np.array([[[-5, 0, -5], [5, 0, -5], [0, 0, 5]]], np.float32)
    z = np.zeros
    tris = Triangles(positions=pos, normals=np.tile([0, 1, 0], (1, 3, 1)).astype(np.float32), uv0=z((1, 3, 2), np.float32),
                     uv1=z((1, 3, 2), np.float32), material=z(1, np.int32), face_normal=np.array([[0, 1, 0]], np.float32),
                     area=np.array([50.0], np.float32), closed=z(1, bool))
    work = probes.ProbeWork(tris=tris, sh_map=np.ones((1, 1, 9, 3), np.float32), albedo=np.full((1, 3), 0.2, np.float32),
                            emission=z((1, 3), np.float32), sky=None, sun=None, lights=[], samples=64, light_samples=8, seed=0)
    points = np.array([[0.0, 1.0, 0.0], [1.0, 2.0, -1.0]])
    pool = cluster.DaskPool("local:2", log=lambda m: None)
    try:
        first, second = sorted(pool.client.nthreads())
        shared = pool.client.scatter([(work, points, pool.bake_tracer)], workers=[first])[0]
        results = [pool.client.submit(probes._cluster_task, shared, (0, 0, 2), workers=[w], allow_other_workers=False,
                                      pure=False).result(timeout=60) for w in (first, second)]
    finally:
        pool.close()
    assert np.array_equal(results[0][1], results[1][1]) and results[0][1][:, 0].max() > 0


def _spawn(args: list[str], log: Path) -> subprocess.Popen:
    return subprocess.Popen(args, stdout=log.open("w"), stderr=subprocess.STDOUT, start_new_session=True)


def test_a_lost_scheduler_is_one_line_and_the_bake_resumes(tmp_path, local_bake):
    """A scheduler and a worker as separate processes (as on a real cluster); the scheduler is
    killed once the first pass's checkpoint exists: the bake stops with one line and exit 2, the
    checkpoint stays, and a local bake resumes from it and equals an uninterrupted bake."""
    path = _scene(tmp_path, bounces=6, density=6)  # long enough to be killed mid-bake
    sched_file = tmp_path / "scheduler.json"
    dask_cli = [sys.executable, "-m", "distributed.cli.dask_scheduler"]
    sched = _spawn([*dask_cli, "--port", "0", "--no-dashboard", "--scheduler-file", str(sched_file)],
                   tmp_path / "scheduler.log")
    worker = None
    try:
        for _ in range(200):
            if sched_file.is_file() and sched_file.stat().st_size:
                break
            time.sleep(0.1)
        worker = _spawn([sys.executable, "-m", "distributed.cli.dask_worker", "--scheduler-file", str(sched_file),
                         "--nworkers", "1", "--nthreads", "1", "--no-dashboard"], tmp_path / "worker.log")
        out = tmp_path / "a.bake"
        env = {**os.environ, "PYTHONPATH": os.pathsep.join(p for p in sys.path if p), "DIRLIGHT_DASK_TIMEOUT": "5s"}
        bake = subprocess.Popen([sys.executable, "-m", "dirlight", "bake", str(path), "--dask", str(sched_file),
                                 "--out", str(out)], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)
        ckpt = tmp_path / "a.bake.partial" / "state.npz"
        for _ in range(1200):
            if ckpt.is_file() or bake.poll() is not None:
                break
            time.sleep(0.1)
        assert ckpt.is_file(), bake.communicate()
        os.killpg(sched.pid, signal.SIGKILL)
        _, err = bake.communicate(timeout=120)
    finally:
        for p in (sched, worker):
            if p is not None and p.poll() is None:
                os.killpg(p.pid, signal.SIGKILL)
    lines = [line for line in err.splitlines() if line.strip() and not line.startswith(("scene:", "dask:"))]
    assert bake.returncode == 2, err
    assert len(lines) == 1 and lines[0].startswith("dirlight: error: the Dask cluster failed during"), lines
    assert ckpt.is_file() and not out.exists()
    resumed = subprocess.run([sys.executable, "-m", "dirlight", "bake", str(path), "--workers", "2", "--out", str(out)],
                             capture_output=True, text=True, env=env)
    assert resumed.returncode == 0 and "resuming after pass" in resumed.stderr, resumed.stderr
    fresh = tmp_path / "fresh.bake"
    assert main(["bake", str(path), "--workers", "2", "--out", str(fresh)]) == 0
    _assert_same_bake(out, fresh)


def test_a_second_local_cluster_takes_large_messages_and_its_workers_keep_glibcs_malloc(monkeypatch):
    """Two local clusters one after the other in one process (the tests do this), each sent an
    array above distributed's offload threshold (10 MiB): both take it. Their workers' environment
    holds no MALLOC_TRIM_THRESHOLD_ (distributed's nannies set it by default; cluster.LOCAL_CONFIG
    unsets it: it pins glibc's mmap threshold, docs/design.md §1.3)."""
    import numpy as np

    big = np.arange(3 * 2**20, dtype=np.float32)  # 12 MiB
    for _ in range(2):
        pool = cluster.DaskPool("local:1", log=lambda m: None)
        try:
            f = pool.client.submit(np.sum, pool.client.scatter(big), dtype=np.float64, pure=False)
            assert f.result(timeout=60) == big.sum(dtype=np.float64)
            env = pool.client.run(os.environ.get, "MALLOC_TRIM_THRESHOLD_")
            assert list(env.values()) == [None]
        finally:
            pool.close()


_NO_DISTRIBUTED = r"""
import runpy, sys
sys.modules["distributed"] = None  # import distributed now raises ImportError
sys.argv = ["dirlight", *sys.argv[1:]]
runpy.run_module("dirlight", run_name="__main__")
"""


def test_dask_without_distributed_is_one_line_naming_the_extra(tmp_path):
    """`--dask` where distributed cannot be imported: exit 2 and one stderr line that names
    pip install 'dirlight[cluster]', before any bake work (no folder, no checkpoint)."""
    path = _scene(tmp_path)
    out = tmp_path / "x.bake"
    r = subprocess.run([sys.executable, "-c", _NO_DISTRIBUTED, "bake", str(path), "--dask", "local:1", "--out", str(out)],
                       capture_output=True, text=True, timeout=300)
    lines = [line for line in r.stderr.splitlines() if line.strip()]
    assert r.returncode == 2, r.stderr
    assert len(lines) == 1 and lines[0].startswith("dirlight: error:") and "pip install 'dirlight[cluster]'" in lines[0], lines
    assert not out.exists() and not out.with_name(out.name + ".partial").exists()


def _imports(module: Path) -> set[str]:
    """Every module a file imports, at its top or inside a function ("from baker import x" -> baker.x)."""
    import ast

    names = set()
    for node in ast.walk(ast.parse(module.read_text())):
        if isinstance(node, ast.Import):
            names.update(a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module:
            names.add(node.module)
            names.update(f"{node.module}.{a.name}" for a in node.names)
    return names


def test_the_cluster_imports_are_one_way_and_distributed_only_inside_functions():
    """baker.cluster does not import baker.bake, and no baker module but baker.bake imports
    baker.cluster (counting imports inside functions); importing the baker does not import
    distributed or dask (the `cluster` extra)."""
    root = Path(__file__).resolve().parents[1] / "baker"
    assert "baker.bake" not in _imports(root / "cluster.py")
    users = sorted(f.stem for f in root.glob("*.py") if f.stem != "cluster" and "baker.cluster" in _imports(f))
    assert users == ["bake"], users
    code = ("import sys, baker.bake, baker.cluster, baker.probes, baker.props, baker.kernels\n"
            "print(sorted(m for m in sys.modules if m.split('.')[0] in ('distributed', 'dask')))")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300)
    assert r.returncode == 0 and r.stdout.strip() == "[]", (r.stdout, r.stderr)
