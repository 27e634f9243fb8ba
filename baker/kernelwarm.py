"""A local Dask cluster's worker preload (baker.cluster.LOCAL_PRELOAD, distributed's `preload`):
imported by each worker as it starts, it loads the compiled gather kernels there (kernels.warm),
so the first gather task of a new worker does not pay for numba's cache."""

from baker import kernels

kernels.warm()
