"""Imported by the Dask forkserver before it forks the workers (baker.forkserver.PRELOAD):
loads the compiled gather kernels once, so every worker it forks starts with them (kernels.warm)."""

from baker import kernels

kernels.warm()
