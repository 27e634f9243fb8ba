#version 330 core
// Depth-only pre-pass of the lightmap pass: lays down the nearest depth so the (expensive)
// lighting shader then runs once per pixel (depth test LEQUAL), not once per overlapping surface.
#if defined VERTEX_SHADER
invariant gl_Position;  // the depth pre-pass and the lighting pass must agree bit for bit
uniform mat4 u_view_proj;
in vec3 in_position;
void main()
{
    gl_Position = u_view_proj * vec4(in_position, 1.0);
}
#elif defined FRAGMENT_SHADER
void main()
{
}
#endif
