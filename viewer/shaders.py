"""GLSL program files: one `.glsl` per program, stage sections, `#include` and defines.

A program file starts with `#version` on line 1 and holds its stages in
`#if defined VERTEX_SHADER ... #elif defined FRAGMENT_SHADER ... #endif` sections (the
moderngl-window layout). `resolve` builds one stage's source: the stage define and the caller's
defines go right after `#version`, `#include "file.glsl"` is expanded recursively (relative to
the including file, then to each search folder), and `#line` directives keep driver messages
pointing into the right file.

Why the line numbers carry the file: Mesa ignores the source-string number of `#line` in its
messages (always "0:LINE"), so file k's lines are numbered k * FILE_LINE_STRIDE + line, and
`StageSource.annotate` turns "0:30012(5)" back into "sh.glsl:12(5)". The main file is k = 0,
so its numbers are readable even undecoded.

Includes are expanded every time they appear (as the C preprocessor does) because a file may be
included from both stage sections; shared files carry `#ifndef` guards against double
definition. Stage sections are not evaluated here, the driver's preprocessor does that.
"""

from __future__ import annotations

import os
import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from baker.errors import DirlightError

SHADERS_ENV = "DIRLIGHT_SHADERS"  # folder that replaces the packaged shaders/ (for shader work)
MAX_INCLUDE_DEPTH = 16  # nesting levels; deeper is surely a mistake
FILE_LINE_STRIDE = 10000  # lines reserved per source file in the #line numbering
STAGES = {"vertex_shader": "VERTEX_SHADER", "fragment_shader": "FRAGMENT_SHADER",
          "geometry_shader": "GEOMETRY_SHADER"}

_INCLUDE = re.compile(r'^\s*#\s*include\s+(.*?)\s*$')
_INCLUDE_NAME = re.compile(r'^"([^"]+)"$')
_CONDITIONAL = re.compile(r"^\s*#\s*(else|elif|endif)\b")
_VERSION = re.compile(r"^#version\s+\d+")
_IDENT = re.compile(r"^[A-Za-z_]\w*$")
# "0:30012(5): error" (Mesa, AMD) and "0(30012) : error" (NVIDIA), optionally after "ERROR: ".
_LOG_LOCATION = re.compile(r"(?m)^(\s*(?:ERROR:\s*)?)\d+(?::(\d+)|\((\d+)\))")


class ShaderError(DirlightError):
    """A shader file cannot be resolved or compiled, or a uniform write names nothing."""


def shader_root() -> Path:
    """The shaders/ folder: $DIRLIGHT_SHADERS if set, else the one beside the viewer package."""
    override = os.environ.get(SHADERS_ENV)
    root = Path(override) if override else Path(__file__).resolve().parent.parent / "shaders"
    if not root.is_dir():
        raise ShaderError(f"shader folder not found: {root}" + (f" (from ${SHADERS_ENV})" if override else ""))
    return root


@dataclass(frozen=True)
class StageSource:
    """One stage's resolved GLSL text; files[k] is the file whose lines are numbered k * stride + n."""

    text: str
    files: tuple[str, ...]

    def annotate(self, log: str) -> str:
        """Rewrite driver locations "S:L" / "S(L)" into "file.glsl:line"."""

        def repl(m: re.Match) -> str:
            line = int(m.group(2) or m.group(3))
            k, n = divmod(line, FILE_LINE_STRIDE)
            name = self.files[k] if k < len(self.files) else f"<source {k}>"
            return f"{m.group(1)}{name}:{n}"

        return _LOG_LOCATION.sub(repl, log)


class _Expander:
    """Recursive #include expansion; collects the file table used for #line numbers."""

    def __init__(self, search: Sequence[Path]) -> None:
        self.search = [Path(p) for p in search]
        self.files: list[Path] = []

    def index(self, path: Path) -> int:
        if path not in self.files:
            self.files.append(path)
        return self.files.index(path)

    def locate(self, name: str, includer: Path, line: int) -> Path:
        candidates = [includer.parent / name] + [d / name for d in self.search]
        for c in candidates:
            if c.is_file():
                return c.resolve()
        where = ", ".join(str(c.parent) for c in candidates)
        raise ShaderError(f'{includer.name}:{line}: #include "{name}" not found (looked in {where})')

    def expand(self, path: Path, lines: list[str], first: int, stack: list[Path]) -> list[str]:
        """lines[first - 1:] of `path`, includes expanded, with #line resyncs."""
        k = self.index(path)
        if len(lines) >= FILE_LINE_STRIDE:
            raise ShaderError(f"{path.name}: {len(lines)} lines, more than the {FILE_LINE_STRIDE - 1} supported")
        out: list[str] = []
        for n, line in enumerate(lines[first - 1 :], start=first):
            m = _INCLUDE.match(line)
            if m is None:
                out.append(line)
                # A group the driver skips also skips our #line directives, so resync on every
                # branch change (the stage sections make half of every program file skipped).
                if _CONDITIONAL.match(line):
                    out.append(f"#line {k * FILE_LINE_STRIDE + n + 1}")
                continue
            name = _INCLUDE_NAME.match(m.group(1))
            if name is None:
                raise ShaderError(f'{path.name}:{n}: malformed #include {m.group(1)} (want #include "file.glsl")')
            target = self.locate(name.group(1), path, n)
            if target in stack:
                chain = " -> ".join(p.name for p in [*stack, target])
                raise ShaderError(f"{path.name}:{n}: #include cycle: {chain}")
            if len(stack) > MAX_INCLUDE_DEPTH:  # the stack holds the program file too
                raise ShaderError(f"{path.name}:{n}: #include nested deeper than {MAX_INCLUDE_DEPTH}")
            body = target.read_text(encoding="utf-8").splitlines()
            if any(_VERSION.match(b.strip()) for b in body):
                raise ShaderError(f"{target.name}: an included file must not have #version")
            out.append(f"#line {self.index(target) * FILE_LINE_STRIDE + 1}")
            out.extend(self.expand(target, body, 1, [*stack, target]))
            out.append(f"#line {k * FILE_LINE_STRIDE + n + 1}")
        return out


def _define_lines(defines: Mapping[str, Any]) -> list[str]:
    out = []
    for key, value in defines.items():
        if not _IDENT.match(key) or key in STAGES.values():
            raise ShaderError(f"bad shader define name {key!r}")
        text = str(int(value)) if isinstance(value, bool) else str(value)
        if "\n" in text:
            raise ShaderError(f"shader define {key} has a newline in its value")
        out.append(f"#define {key} {text}".rstrip())
    return out


def resolve(path: Path, stage: str, defines: Mapping[str, Any] | None = None,
            search: Sequence[Path] = ()) -> StageSource:
    """Program file -> the GLSL source of one stage ("VERTEX_SHADER", "FRAGMENT_SHADER", ...)."""
    path = Path(path).resolve()
    if stage not in STAGES.values():
        raise ShaderError(f"unknown shader stage {stage!r} (one of {', '.join(STAGES.values())})")
    if not path.is_file():
        raise ShaderError(f"shader file not found: {path}")
    lines = path.read_text(encoding="utf-8").splitlines()
    if not lines or not _VERSION.match(lines[0]):
        raise ShaderError(f"{path.name}: line 1 must be #version (got {lines[0] if lines else 'an empty file'!r})")
    exp = _Expander(search)
    head = [lines[0], f"#define {stage}", *_define_lines(defines or {}), "#line 2"]
    body = exp.expand(path, lines, 2, [path])
    return StageSource("\n".join(head + body) + "\n", tuple(p.name for p in exp.files))


def program_path(name: str | Path) -> Path:
    """"lightmap" -> shaders/lightmap.glsl; a path with a suffix is taken as is."""
    p = Path(name)
    return p if p.suffix else shader_root() / f"{p}.glsl"


def load_program(ctx, name: str | Path, defines: Mapping[str, Any] | None = None):
    """Compile and link a program file into a moderngl.Program; errors name file and line."""
    import moderngl

    path = program_path(name)
    if not path.is_file():
        raise ShaderError(f"shader file not found: {path}")
    text = path.read_text(encoding="utf-8")
    search = [shader_root()]
    sources: dict[str, StageSource] = {}
    for kw, stage in STAGES.items():
        if re.search(rf"defined\s*\(?\s*{stage}\b", text):
            sources[kw] = resolve(path, stage, defines, search)
    for kw in ("vertex_shader", "fragment_shader"):
        if kw not in sources:
            raise ShaderError(f"{path.name}: has no {STAGES[kw]} section")
    try:
        prog = ctx.program(**{kw: s.text for kw, s in sources.items()})
    except moderngl.Error as e:
        # Includes are expanded outside the stage sections, so every stage has the same file table.
        log = sources["fragment_shader"].annotate(str(e))
        raise ShaderError(f"{path.name}: {log.strip()}") from None
    prog.extra = {"name": path.name}
    return prog


def program_name(prog) -> str:
    """The file a program was loaded from (for messages)."""
    return (prog.extra or {}).get("name", "program")


def set_uniforms(prog, values: Mapping[str, Any]) -> None:
    """Write uniforms by name; a name the program does not have (or optimised out) is an error.

    Matrices are numpy (4, 4)/(3, 3) in the column-vector convention (M @ p) and are transposed
    here into GL's column-major order; (n, 3) float arrays fill vec3[n] uniforms.
    """
    import moderngl

    for name, value in values.items():
        member = prog.get(name, None)
        if not isinstance(member, moderngl.Uniform):
            active = ", ".join(k for k in prog if isinstance(prog[k], moderngl.Uniform))
            raise ShaderError(f"{program_name(prog)}: no active uniform '{name}' (active: {active})")
        if isinstance(value, np.ndarray):
            arr = value.T if member.matrix else value
            n = member.dimension * member.array_length
            if arr.size != n:
                raise ShaderError(f"{program_name(prog)}: uniform '{name}' takes {n} floats, "
                                  f"got an array of shape {value.shape}")
            member.write(np.ascontiguousarray(arr, dtype=np.float32).tobytes())
        elif isinstance(value, (tuple, list)):
            member.value = tuple(value)
        else:
            member.value = value
