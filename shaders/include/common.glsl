// Constants and the attribute-less full-screen triangle shared by every pass.
#ifndef COMMON_GLSL
#define COMMON_GLSL

const float PI = 3.14159265358979;

// One triangle covering clip space [-1, 1]^2 from gl_VertexID 0, 1, 2 (no vertex buffer):
// (-1, -1), (3, -1), (-1, 3). One triangle, not two, so no pixel is shaded twice on the diagonal.
vec2 fullscreen_position(int id)
{
    return vec2(float((id << 1) & 2), float(id & 2)) * 2.0 - 1.0;
}

#endif
