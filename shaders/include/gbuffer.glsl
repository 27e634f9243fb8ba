// The deferred occluder passes' view of the G-buffer: the world position under a pixel from the
// depth buffer (viewer/camera.py ray_basis), without the inverse view-projection.
#ifndef GBUFFER_GLSL
#define GBUFFER_GLSL

// distance along the view axis from the window depth, as n f / (n + (1 - d)(f - n)): 1 - d is
// exact for a 24-bit depth in float32, where the inverse view-projection would lose millimetres
vec3 gbuffer_position(float depth, ivec2 px, vec2 size, vec3 eye, mat3 ray_basis, float near, float far)
{
    float z = near * far / (near + (1.0 - depth) * (far - near));
    return eye + (ray_basis * vec3((vec2(px) + 0.5) / size * 2.0 - 1.0, 1.0)) * z;
}

#endif
