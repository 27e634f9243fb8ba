"""viewer.shaders resolver as plain string tests (no GL), plus driver-message mapping on GL."""

from __future__ import annotations

import re

import numpy as np
import pytest

from viewer.shaders import (
    FILE_LINE_STRIDE,
    MAX_INCLUDE_DEPTH,
    ShaderError,
    load_program,
    resolve,
    set_uniforms,
    shader_root,
)

PROGRAM = """#version 330 core
#include "a.glsl"
#if defined VERTEX_SHADER
void main() { gl_Position = vec4(a(), 0.0, 0.0, 1.0); }
#elif defined FRAGMENT_SHADER
out vec4 f_color;
void main() { f_color = vec4(a()); }
#endif
"""


def write(tmp_path, files: dict[str, str]):
    for name, text in files.items():
        p = tmp_path / name
        p.parent.mkdir(parents=True, exist_ok=True)
        p.write_text(text)
    return tmp_path


def logical_lines(text: str) -> list[tuple[int, str]]:
    """Apply #line directives the way GLSL >= 3.30 does: the line after '#line N' is N."""
    out, n = [], 1
    for line in text.splitlines():
        m = re.match(r"#line (\d+)$", line)
        if m:
            n = int(m.group(1))
            continue
        out.append((n, line))
        n += 1
    return out


def test_nested_includes_expand_in_order_with_line_numbers(tmp_path):
    write(tmp_path, {"main.glsl": PROGRAM, "a.glsl": '// a\n#include "sub/b.glsl"\nfloat a() { return b(); }\n',
                     "sub/b.glsl": "// b\nfloat b() { return 1.0; }\n"})
    src = resolve(tmp_path / "main.glsl", "VERTEX_SHADER")
    assert src.text.splitlines()[0] == "#version 330 core"
    assert src.files == ("main.glsl", "a.glsl", "b.glsl")
    lines = dict((text, n) for n, text in logical_lines(src.text))
    # Each line is numbered file_index * stride + its line in its own file.
    assert lines["float b() { return 1.0; }"] == 2 * FILE_LINE_STRIDE + 2
    assert lines["float a() { return b(); }"] == 1 * FILE_LINE_STRIDE + 3
    assert lines["#if defined VERTEX_SHADER"] == 3
    assert lines["#elif defined FRAGMENT_SHADER"] == 5
    assert src.text.index("float b()") < src.text.index("float a()") < src.text.index("void main")


def test_line_numbers_resync_after_skipped_sections(tmp_path):
    # In the fragment stage the vertex section (and the include inside it) is skipped by the
    # driver's preprocessor, #line directives included; the resync after #elif must fix it.
    prog = ('#version 330 core\n#if defined VERTEX_SHADER\n#include "big.glsl"\nvoid main() {}\n'
            "#elif defined FRAGMENT_SHADER\nvoid main() {}\n#endif\n")
    write(tmp_path, {"p.glsl": prog, "big.glsl": "\n".join(f"// {i}" for i in range(50)) + "\n"})
    text = resolve(tmp_path / "p.glsl", "FRAGMENT_SHADER").text.splitlines()
    elif_at = text.index("#elif defined FRAGMENT_SHADER")
    assert text[elif_at + 1] == "#line 6"


def test_defines_and_stage_follow_version(tmp_path):
    write(tmp_path, {"main.glsl": PROGRAM, "a.glsl": "float a() { return 1.0; }\n"})
    src = resolve(tmp_path / "main.glsl", "FRAGMENT_SHADER", {"SAMPLES": 16, "USE_SKY": True, "EMPTY": ""})
    head = src.text.splitlines()[:6]
    assert head == ["#version 330 core", "#define FRAGMENT_SHADER", "#define SAMPLES 16",
                    "#define USE_SKY 1", "#define EMPTY", "#line 2"]
    with pytest.raises(ShaderError, match="bad shader define"):
        resolve(tmp_path / "main.glsl", "FRAGMENT_SHADER", {"not valid": 1})
    with pytest.raises(ShaderError, match="bad shader define"):
        resolve(tmp_path / "main.glsl", "FRAGMENT_SHADER", {"VERTEX_SHADER": 1})


def test_missing_version_is_an_error(tmp_path):
    write(tmp_path, {"p.glsl": "\n#version 330 core\nvoid main() {}\n", "q.glsl": ""})
    with pytest.raises(ShaderError, match="line 1 must be #version"):
        resolve(tmp_path / "p.glsl", "VERTEX_SHADER")
    with pytest.raises(ShaderError, match="empty file"):
        resolve(tmp_path / "q.glsl", "VERTEX_SHADER")


def test_included_file_with_version_is_an_error(tmp_path):
    write(tmp_path, {"main.glsl": PROGRAM, "a.glsl": "#version 330 core\nfloat a() { return 1.0; }\n"})
    with pytest.raises(ShaderError, match="a.glsl: an included file must not have #version"):
        resolve(tmp_path / "main.glsl", "VERTEX_SHADER")


def test_circular_include_names_the_chain(tmp_path):
    write(tmp_path, {"main.glsl": PROGRAM, "a.glsl": '#include "b.glsl"\n', "b.glsl": '\n#include "a.glsl"\n'})
    with pytest.raises(ShaderError, match=r"b.glsl:2: #include cycle: main.glsl -> a.glsl -> b.glsl -> a.glsl"):
        resolve(tmp_path / "main.glsl", "VERTEX_SHADER")


def test_self_include_is_a_cycle(tmp_path):
    write(tmp_path, {"main.glsl": '#version 330 core\n#include "main.glsl"\n'})
    with pytest.raises(ShaderError, match="cycle: main.glsl -> main.glsl"):
        resolve(tmp_path / "main.glsl", "VERTEX_SHADER")


def test_include_depth_limit(tmp_path):
    files = {f"f{i}.glsl": f'#include "f{i + 1}.glsl"\n' for i in range(MAX_INCLUDE_DEPTH + 2)}
    files["main.glsl"] = '#version 330 core\n#include "f0.glsl"\n'
    write(tmp_path, files)
    with pytest.raises(ShaderError, match=f"nested deeper than {MAX_INCLUDE_DEPTH}"):
        resolve(tmp_path / "main.glsl", "VERTEX_SHADER")


def test_missing_include_names_file_and_line(tmp_path):
    write(tmp_path, {"main.glsl": '#version 330 core\n\n#include "nowhere.glsl"\n'})
    with pytest.raises(ShaderError, match=r'main.glsl:3: #include "nowhere.glsl" not found'):
        resolve(tmp_path / "main.glsl", "VERTEX_SHADER")


def test_malformed_include(tmp_path):
    write(tmp_path, {"main.glsl": "#version 330 core\n#include <a.glsl>\n"})
    with pytest.raises(ShaderError, match="malformed #include"):
        resolve(tmp_path / "main.glsl", "VERTEX_SHADER")


def test_diamond_include_is_expanded_twice_and_guards_work(tmp_path):
    # Expanded at every #include (a file can be included from both stage sections); the
    # #ifndef guard is what keeps one definition.
    guarded = "#ifndef C_GLSL\n#define C_GLSL\nconst float C = 1.0;\n#endif\n"
    write(tmp_path, {"main.glsl": '#version 330 core\n#include "x.glsl"\n#include "y.glsl"\n',
                     "x.glsl": '#include "c.glsl"\n', "y.glsl": '#include "c.glsl"\n', "c.glsl": guarded})
    src = resolve(tmp_path / "main.glsl", "VERTEX_SHADER")
    assert src.text.count("const float C = 1.0;") == 2
    assert src.text.count("#ifndef C_GLSL") == 2


def test_search_path_and_unknown_stage(tmp_path):
    write(tmp_path, {"progs/main.glsl": PROGRAM, "lib/a.glsl": "float a() { return 1.0; }\n"})
    src = resolve(tmp_path / "progs/main.glsl", "VERTEX_SHADER", search=[tmp_path / "lib"])
    assert "float a()" in src.text
    with pytest.raises(ShaderError, match="unknown shader stage"):
        resolve(tmp_path / "progs/main.glsl", "COMPUTE", search=[tmp_path / "lib"])


def test_annotate_maps_driver_locations_to_files():
    from viewer.shaders import StageSource

    src = StageSource("", ("main.glsl", "sh.glsl"))
    mesa = f"0:{FILE_LINE_STRIDE + 12}(5): error: `x' undeclared\n0:7(1): error: y"
    assert src.annotate(mesa) == "sh.glsl:12(5): error: `x' undeclared\nmain.glsl:7(1): error: y"
    nvidia = f"0({FILE_LINE_STRIDE + 3}) : error C1008: undefined variable"
    assert src.annotate(nvidia) == "sh.glsl:3 : error C1008: undefined variable"


def test_env_override_of_shader_root(tmp_path, monkeypatch):
    monkeypatch.setenv("DIRLIGHT_SHADERS", str(tmp_path))
    assert shader_root() == tmp_path
    monkeypatch.setenv("DIRLIGHT_SHADERS", str(tmp_path / "missing"))
    with pytest.raises(ShaderError, match="DIRLIGHT_SHADERS"):
        shader_root()


def test_every_shipped_program_resolves():
    root = shader_root()
    programs = sorted(root.glob("*.glsl"))
    assert {p.stem for p in programs} >= {"lightmap", "sky", "tonemap", "text"}
    for p in programs:
        for stage in ("VERTEX_SHADER", "FRAGMENT_SHADER"):
            resolve(p, stage, search=[root])


# ---------------------------------------------------------------- with GL
def test_compile_error_points_into_the_included_file(ctx, tmp_path):
    write(tmp_path, {"main.glsl": PROGRAM, "a.glsl": "// a\n\nfloat a() { return undeclared_name; }\n"})
    with pytest.raises(ShaderError) as err:
        load_program(ctx, tmp_path / "main.glsl")
    assert "a.glsl:3" in str(err.value)
    assert str(err.value).startswith("main.glsl:")


def test_compile_error_in_fragment_section_has_its_own_line(ctx, tmp_path):
    prog = PROGRAM.replace("f_color = vec4(a());", "f_color = vec4(a()) + oops;")
    write(tmp_path, {"main.glsl": prog, "a.glsl": "float a() { return 1.0; }\n"})
    with pytest.raises(ShaderError, match="main.glsl:7"):
        load_program(ctx, tmp_path / "main.glsl")


def test_uniform_writes_fail_loudly(ctx):
    prog = load_program(ctx, "tonemap")
    with pytest.raises(ShaderError, match="no active uniform 'u_exposur'.*u_exposure"):
        set_uniforms(prog, {"u_exposur": 1.0})
    with pytest.raises(ShaderError, match="takes 1 floats"):
        set_uniforms(prog, {"u_exposure": np.ones(3)})
    prog.release()
