#version 330 core
// Seam view: lightmap UV seam edges drawn as lines over the lit scene (baker/seams.py finds them).
// Stitched seams green, creases (left alone: the true lighting jumps there) orange. The colour is a
// bright radiance so that a 1-pixel line survives the shot's supersampling box filter.

#if defined VERTEX_SHADER

uniform mat4 u_view_proj;
in vec3 in_position;
in float in_crease;
out float v_crease;

void main()
{
    v_crease = in_crease;
    gl_Position = u_view_proj * vec4(in_position, 1.0);
    gl_Position.z -= 2e-4 * gl_Position.w;  // in front of the surface the edge lies on
}

#elif defined FRAGMENT_SHADER

uniform float u_intensity;
in float v_crease;
out vec4 f_radiance;

void main()
{
    vec3 colour = mix(vec3(0.0, 1.0, 0.0), vec3(1.0, 0.3, 0.0), v_crease);
    f_radiance = vec4(u_intensity * colour, 1.0);
}

#endif
