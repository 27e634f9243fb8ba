"""The frame graph: passes that declare the targets they read and write, compiled into the order
they run in, with the passes whose outputs nobody reads culled (after Filament's FrameGraph and
Falcor's RenderGraph: docs/design.md "The frame graph").

Declarations follow one rule, so that culling is sound: a pass that keeps any of a target's
previous content (it blends onto it, tests against it, draws only some of its pixels) lists the
target in `reads` as well as in `writes`; a target only in `writes` is overwritten whole (cleared,
or drawn over every pixel). Compiling walks the passes from the last to the first with the set
of targets still needed (at first: the outputs asked for): a pass is kept when it writes one of
them; a kept pass then needs what it reads and no longer needs what it overwrites whole.

The graph validates too: every target a kept pass reads must be written by an earlier kept pass
or be external (given with the frame).
"""

from __future__ import annotations

import contextlib
from collections.abc import Callable, Sequence
from contextlib import AbstractContextManager
from dataclasses import dataclass

from viewer.frame import Frame
from viewer.passes.base import Pass

PassHook = Callable[[str], AbstractContextManager]  # pass name -> context wrapped around its render()


class GraphError(ValueError):
    """A graph that cannot run: a target read before any pass writes it, or an output nobody writes."""


@dataclass(frozen=True)
class FrameGraph:
    """The passes to run, in order (`passes`), and those culled (`culled`, by name)."""

    passes: tuple[Pass, ...]
    culled: tuple[str, ...]
    outputs: tuple[str, ...]

    @classmethod
    def compile(cls, declared: Sequence[Pass], outputs: Sequence[str], external: Sequence[str] = ()) -> FrameGraph:
        """Order `declared` (the order they are declared in), cull, validate (module docstring)."""
        needed, keep = set(outputs), []
        for p in reversed(declared):
            if needed & set(p.writes):
                keep.append(p)
                needed -= set(p.writes) - set(p.reads)
                needed |= set(p.reads)
        keep.reverse()
        written = set(external)
        for p in keep:
            missing = [t for t in p.reads if t not in written]
            if missing:
                raise GraphError(f"pass '{p.name}' reads {missing} before any pass writes them")
            written.update(p.writes)
        unmade = [t for t in outputs if t not in written]
        if unmade:
            raise GraphError(f"no pass writes the output {unmade}")
        kept = {id(p) for p in keep}
        return cls(tuple(keep), tuple(p.name for p in declared if id(p) not in kept), tuple(outputs))

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(p.name for p in self.passes)

    def execute(self, frame: Frame, hook: PassHook | None = None) -> None:
        """Run the passes in order; hook(name) wraps each one's render (bench times them by it)."""
        for p in self.passes:
            with hook(p.name) if hook else contextlib.nullcontext():
                p.render(frame)
