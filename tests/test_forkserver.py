"""baker/forkserver.py: which --dask specs name a local cluster, that starting the forkserver again
reuses the one server, and how it is started: a fork of a process without other threads, a fresh
interpreter beside one."""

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


_PROBE = r"""
import os, sys, threading, time
from multiprocessing import forkserver as mp
from baker import forkserver
if sys.argv[1] == "thread":  # another Python thread: no fork of this process
    threading.Thread(target=time.sleep, args=(5,), daemon=True).start()
forkserver.start()
pid = mp._forkserver._forkserver_pid
mine = open("/proc/self/cmdline", "rb").read()
print("fork" if open(f"/proc/{pid}/cmdline", "rb").read() == mine else "exec")  # a fork runs our command line
print(os.getpid() == int(open(f"/proc/{pid}/stat").read().split(")")[1].split()[1]))  # its parent
import multiprocessing
ctx = multiprocessing.get_context("forkserver")
with ctx.Pool(1) as pool:  # a process forked from it runs a task
    print(pool.apply(os.getppid) == pid)
"""


def test_the_forkserver_is_a_fork_of_a_process_without_threads_and_a_fresh_interpreter_beside_one():
    """forkserver.start() forks the server from this process when no other Python thread runs (it
    then starts with this process's modules), and starts a fresh interpreter otherwise; either way
    it is this process's child and forks working processes."""
    import subprocess
    import sys

    for case, how in (("alone", "fork"), ("thread", "exec")):
        r = subprocess.run([sys.executable, "-c", _PROBE, case], capture_output=True, text=True, timeout=120)
        assert r.returncode == 0, r.stderr
        assert r.stdout.split() == [how, "True", "True"], (case, r.stdout, r.stderr)


def test_a_forked_forkserver_keeps_none_of_its_parents_files():
    """The forked server closes every file it inherited but its own sockets and the standard
    streams: a pipe the parent holds open must see its end when the parent closes it."""
    import subprocess
    import sys

    code = r"""
import os
from multiprocessing import forkserver as mp
r, w = os.pipe()
from baker import forkserver
forkserver.start()
pid = mp._forkserver._forkserver_pid
import multiprocessing
p = multiprocessing.get_context("forkserver").Process(target=os.getpid)
p.start(); p.join()  # the server has closed what it inherited before it serves
targets = {os.readlink(f"/proc/{pid}/fd/{fd}") for fd in os.listdir(f"/proc/{pid}/fd")}
print(os.readlink(f"/proc/self/fd/{w}") in targets, os.readlink(f"/proc/self/fd/{r}") in targets, p.exitcode)
"""
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    assert r.stdout.split() == ["False", "False", "0"], (r.stdout, r.stderr)
