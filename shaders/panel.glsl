#version 330 core
// Dear ImGui's draw lists (viewer/passes/panel.py): screen-space triangles, vertex colours times
// the font atlas / white texel, alpha blended over the display output. The colours are sRGB
// already (ImGui's style), so they are written as they are.

#if defined VERTEX_SHADER

uniform vec2 u_display;  // ImGui's display size, pixels

in vec2 in_position;     // pixels, origin top-left, y down
in vec2 in_texcoord_0;
in vec4 in_color_0;      // RGBA8 unorm

out vec2 v_uv;
out vec4 v_color;

void main()
{
    v_uv = in_texcoord_0;
    v_color = in_color_0;
    vec2 ndc = in_position / u_display * 2.0 - 1.0;
    gl_Position = vec4(ndc.x, -ndc.y, 0.0, 1.0);
}

#elif defined FRAGMENT_SHADER

uniform sampler2D u_texture;

in vec2 v_uv;
in vec4 v_color;

out vec4 f_color;

void main()
{
    f_color = v_color * texture(u_texture, v_uv);
}

#endif
