"""GLSL 330 programs: textured and vertex-coloured, both writing RGB, camera-space z and instance id.

The vertex shader gets ``u_mvp`` (projection @ model-view, composed in float64 on the CPU around a
per-drawable origin, so float32 only ever sees camera-relative metres) and ``u_zrow``, the third
row of the model-view, giving camera-space z exactly as the CPU would. Ids are written as
``instance_id + 1`` into a float target cleared to 0, so the readback minus 1 is -1 where nothing
was drawn (float32 holds integers exactly below 2**24).
"""

VERTEX_TEXTURED = """
#version 330
uniform mat4 u_mvp;
uniform vec4 u_zrow;
in vec3 in_pos;
in vec2 in_uv;
out vec2 v_uv;
out float v_z;
void main() {
    vec4 p = vec4(in_pos, 1.0);
    v_uv = in_uv;
    v_z = dot(u_zrow, p);
    gl_Position = u_mvp * p;
}
"""

FRAGMENT_TEXTURED = """
#version 330
uniform sampler2D u_tex;
uniform float u_id;
in vec2 v_uv;
in float v_z;
layout(location = 0) out vec4 f_rgb;
layout(location = 1) out float f_depth;
layout(location = 2) out float f_id;
void main() {
    f_rgb = vec4(texture(u_tex, v_uv).rgb, 1.0);
    f_depth = v_z;
    f_id = u_id;
}
"""

VERTEX_COLOURED = """
#version 330
uniform mat4 u_mvp;
uniform vec4 u_zrow;
in vec3 in_pos;
in vec3 in_color;
out vec3 v_color;
out float v_z;
void main() {
    vec4 p = vec4(in_pos, 1.0);
    v_color = in_color;
    v_z = dot(u_zrow, p);
    gl_Position = u_mvp * p;
}
"""

FRAGMENT_COLOURED = """
#version 330
uniform float u_id;
in vec3 v_color;
in float v_z;
layout(location = 0) out vec4 f_rgb;
layout(location = 1) out float f_depth;
layout(location = 2) out float f_id;
void main() {
    f_rgb = vec4(v_color, 1.0);
    f_depth = v_z;
    f_id = u_id;
}
"""
