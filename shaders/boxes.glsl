#version 330 core
// Debug view: boxes as lines (the prop volumes' grids placed in the world), depth-tested against
// the scene, in a bright radiance so a 1-pixel line reads at any exposure.

#if defined VERTEX_SHADER
uniform mat4 u_view_proj;
in vec3 in_position;  // world space
void main()
{
    gl_Position = u_view_proj * vec4(in_position, 1.0);
    gl_Position.z -= 2e-4 * gl_Position.w;
}

#elif defined FRAGMENT_SHADER
uniform vec3 u_colour;
out vec4 f_radiance;
void main() { f_radiance = vec4(u_colour, 1.0); }
#endif
