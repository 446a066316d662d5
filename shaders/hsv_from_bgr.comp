#version 450
// Colour conversion of a camera image to HSV, for the colour term of the SoG similarity (the
// paper's Section 4: colours are compared in HSV, hue on a circle). Mirrors CpuHsvConverter in
// src/generative/hsv_image.cc operation for operation, so that both agree to float rounding.
//
// Input: packed 8-bit BGR pixels (OpenCV's order), four bytes per uint, little endian.
// Output: three floats per pixel: hue in [0, 1) as a fraction of a turn, saturation and value in
// [0, 1].

layout(local_size_x_id = 0) in;

layout(std430, binding = 0) readonly buffer Bgr { uint bgr_words[]; };
layout(std430, binding = 1) writeonly buffer Hsv { float hsv[]; };

layout(push_constant) uniform Push { uint pixel_count; } push;

float ByteAt(uint byte_index) {
  const uint word = bgr_words[byte_index >> 2u];
  return float((word >> (8u * (byte_index & 3u))) & 0xffu);
}

void main() {
  // Large images are dispatched as a 2D grid of workgroups (maxComputeWorkGroupCount[0] can be
  // as low as 65535); the pixel index runs row-major over that grid.
  const uint i = gl_GlobalInvocationID.y * (gl_NumWorkGroups.x * gl_WorkGroupSize.x) +
                 gl_GlobalInvocationID.x;
  if (i >= push.pixel_count) return;
  const float b = ByteAt(3u * i) / 255.0;
  const float g = ByteAt(3u * i + 1u) / 255.0;
  const float r = ByteAt(3u * i + 2u) / 255.0;

  const float maxc = max(r, max(g, b));
  const float minc = min(r, min(g, b));
  const float delta = maxc - minc;
  const float v = maxc;
  const float s = maxc > 0.0 ? delta / maxc : 0.0;
  float h = 0.0;
  if (delta > 0.0) {
    if (maxc == r) {
      h = (g - b) / delta;
    } else if (maxc == g) {
      h = (b - r) / delta + 2.0;
    } else {
      h = (r - g) / delta + 4.0;
    }
    h = h / 6.0;
    if (h < 0.0) h += 1.0;
    if (h >= 1.0) h -= 1.0;
  }
  hsv[3u * i] = h;
  hsv[3u * i + 1u] = s;
  hsv[3u * i + 2u] = v;
}
