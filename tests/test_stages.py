"""lab.stages: the stage timers charge each second once, and a stage the bake runs on a thread
beside its passes (the bounce albedo, the checkpoints) gets a row of its own outside the sum."""

from __future__ import annotations

import threading
import time

from scenegen import quad, write_scene

from lab import stages

TOML = ('[sky]\nradiance = [0.5, 0.5, 0.5]\n[bake]\ntexel_density = 2\nsamples = 16\nbounces = 2\n'
        '[[camera]]\nname = "a"\nposition = [0, 3, 6]\ntarget = [0, 0, 0]\n')


def test_nested_stages_are_exclusive_and_a_thread_is_timed_on_its_own():
    t = stages.Timers()
    inner = t.wrap("inner", lambda: time.sleep(0.05))

    def outer_body():
        time.sleep(0.05)
        inner()

    outer = t.wrap("outer", outer_body)
    outer()
    assert t.calls == {"outer": 1, "inner": 1}
    assert 0.04 < t.seconds["inner"] < 0.2 and 0.04 < t.seconds["outer"] < 0.2  # outer's own 0.05 s, not 0.1

    side = t.wrap("side", lambda: time.sleep(0.1))
    t.stack.append(["main", time.perf_counter(), time.process_time()])  # a main-thread stage running
    th = threading.Thread(target=side)
    th.start()
    th.join()
    assert len(t.stack) == 1 and t.stack[0][0] == "main"  # the thread left the main stack alone
    assert "side" not in t.seconds and t.calls["side" + stages.BESIDE] == 1
    assert 0.09 < t.seconds["side" + stages.BESIDE] < 0.5


def test_a_profiled_bake_lists_the_threaded_stages_outside_the_total(tmp_path):
    from baker import bake
    from baker.scene import load_scene

    path = write_scene(tmp_path / "s", {"ground": quad([0, 0, 0], [2, 2], 1, "ground")}, TOML)
    scene = load_scene(path)
    res = stages.profile_bake(scene, bake.resolve_config(scene, workers=1))
    rows = {r["stage"]: r for r in res["rows"]}
    assert rows["checkpoint" + stages.BESIDE]["calls"] == 3  # one per gather pass (bounces + 1), beside the next
    assert rows["setup: bounce albedo" + stages.BESIDE]["calls"] == 1
    assert rows["checkpoint"]["calls"] == 0 and rows["setup: bounce albedo"]["calls"] == 0
    # the stages timed on the bake's thread do not overlap: were one timed inside another, their sum
    # would pass the bake's own wall time and the unclaimed rest would be negative
    assert rows["other (unclaimed)"]["seconds"] >= 0.0
    assert 0.0 < rows["trace (worker passes)"]["seconds"] < res["total_seconds"]
    assert "checkpoint" + stages.BESIDE in stages.markdown(res)
