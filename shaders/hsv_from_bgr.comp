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

// One pixel's HSV from its bytes.
vec3 PixelHsv(float b, float g, float r) {
  b /= 255.0;
  g /= 255.0;
  r /= 255.0;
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
  return vec3(h, s, v);
}

float ByteOf(uvec3 words, uint k) {  // byte k (0..11) of three little-endian words
  const uint word = k < 4u ? words.x : (k < 8u ? words.y : words.z);
  return float((word >> (8u * (k & 3u))) & 0xffu);
}

void main() {
  // Four pixels per invocation: their twelve bytes are three whole words, read once each (a
  // byte-by-byte read costs a load per byte on CPU drivers). Large images are dispatched as a 2D
  // grid of workgroups (maxComputeWorkGroupCount[0] can be as low as 65535); the quad index runs
  // row-major over that grid.
  const uint q = gl_GlobalInvocationID.y * (gl_NumWorkGroups.x * gl_WorkGroupSize.x) + gl_GlobalInvocationID.x;
  const uint first = 4u * q;
  if (first >= push.pixel_count) return;
  const uint pixels = min(4u, push.pixel_count - first);
  const uint word_count = (3u * push.pixel_count + 3u) / 4u;  // the words the input has
  const uint w0 = 3u * q;
  const uvec3 words = uvec3(bgr_words[w0], w0 + 1u < word_count ? bgr_words[w0 + 1u] : 0u,
                            w0 + 2u < word_count ? bgr_words[w0 + 2u] : 0u);
  for (uint p = 0u; p < pixels; ++p) {
    const vec3 hsv_pixel = PixelHsv(ByteOf(words, 3u * p), ByteOf(words, 3u * p + 1u), ByteOf(words, 3u * p + 2u));
    hsv[3u * (first + p)] = hsv_pixel.x;
    hsv[3u * (first + p) + 1u] = hsv_pixel.y;
    hsv[3u * (first + p) + 2u] = hsv_pixel.z;
  }
}
