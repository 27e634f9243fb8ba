"""baker.tracer.Tracer with threads: a closest-hit batch split over threads gives every ray the
hit one thread gives it, bit for bit, with and without alpha cut-outs (whose stochastic layers
are hashed from each ray's index in the whole batch)."""

from __future__ import annotations

import numpy as np
import pytest

from baker import tracer as tracer_mod
from baker.tracer import Cutout, Tracer


def _soup(n: int = 3000, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    centres = rng.uniform(-3, 3, (n, 1, 3))
    return (centres + rng.uniform(-0.4, 0.4, (n, 3, 3))).astype(np.float32)


def _cutout(n: int) -> Cutout:
    mode = np.where(np.arange(n) % 3 == 0, tracer_mod.MODES["BLEND"], tracer_mod.MODES["OPAQUE"]).astype(np.int8)
    mode[1::3] = tracer_mod.MODES["MASK"]
    alpha = np.tile(np.linspace(0.1, 0.9, n, dtype=np.float32)[:, None], (1, 3))
    return Cutout(mode=mode, cutoff=np.full(n, 0.5, np.float32), alpha=alpha,
                  uv0=np.zeros((n, 3, 2), np.float32), texture=np.full(n, -1, np.int32), textures=[])


@pytest.mark.parametrize("with_cutout", [False, True])
def test_threads_split_the_batch_and_change_no_hit(with_cutout, monkeypatch):
    monkeypatch.setattr(tracer_mod, "THREAD_RAYS", 1000)  # a small batch still splits
    tris = _soup()
    cut = _cutout(len(tris)) if with_cutout else None
    rng = np.random.default_rng(1)
    o = rng.uniform(-4, 4, (5003, 3)).astype(np.float32)
    d = rng.normal(size=(5003, 3)).astype(np.float32)
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    one = Tracer(tris, cut, threads=1).intersect(o, d)
    three = Tracer(tris, cut, threads=3).intersect(o, d)
    assert set(one) == set(three)
    for k in one:
        assert np.array_equal(one[k], three[k]), k
    assert (one["geomID"] >= 0).mean() > 0.2  # the rays do hit the soup
