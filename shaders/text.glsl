#version 330 core
// Screen-space text overlay: one quad per character cell, glyphs from a 1-channel bitmap font.

#if defined VERTEX_SHADER

uniform vec2 u_viewport;  // framebuffer size, pixels

in vec2 in_position;    // pixels, origin top-left, y down
in vec2 in_texcoord_0;  // font atlas texel coordinates

out vec2 v_uv;

void main()
{
    v_uv = in_texcoord_0;
    vec2 ndc = in_position / u_viewport * 2.0 - 1.0;
    gl_Position = vec4(ndc.x, -ndc.y, 0.0, 1.0);
}

#elif defined FRAGMENT_SHADER

uniform sampler2D u_font;  // R8, nearest filtering
uniform vec4 u_color;
uniform vec4 u_background;

in vec2 v_uv;

out vec4 f_color;

void main()
{
    float ink = texelFetch(u_font, ivec2(floor(v_uv)), 0).r;
    f_color = mix(u_background, u_color, ink);
}

#endif
