#version 450
// Test kernel for the GPU layer: out[i] = push.scale * in[i] + SPEC_OFFSET, with the offset a
// specialisation constant and the workgroup size another.
layout(local_size_x_id = 0) in;
layout(constant_id = 1) const float kOffset = 0.0;
layout(std430, binding = 0) readonly buffer In { float values_in[]; };
layout(std430, binding = 1) writeonly buffer Out { float values_out[]; };
layout(push_constant) uniform Push { uint count; float scale; } push;
void main() {
  const uint i = gl_GlobalInvocationID.x;
  if (i < push.count) values_out[i] = push.scale * values_in[i] + kOffset;
}
