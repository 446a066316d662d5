#version 450
// HOG block histograms (Dalal and Triggs, CVPR 2005; Sridhar et al., ICCV 2013, Section 5.3):
// one invocation per block of every pyramid level. Mirrors CpuHogScorer::Gradients and
// BlockHistogram in src/discriminative/hog_cpu.cc (same formulas, same summation order); the host
// side is src/discriminative/hog_vulkan.cc.
//   gradient  centred differences, BORDER_REFLECT_101; magnitude; OpenCV's polynomial atan;
//             orientation (unsigned or signed) voted into the two nearest bins
//   votes     each pixel of the 2x2-cell block into each cell with the host's Gaussian x tent
//             weight (BlockPixelWeights)
layout(local_size_x_id = 0) in;

// Per level, 10 uints: width, height, image offset (floats), blocks_x, blocks_y, first block,
// windows_x, windows_y, first window, 0.
layout(std430, binding = 0) readonly buffer Levels { uint levels[]; };
layout(std430, binding = 1) readonly buffer Image { float image[]; };
layout(std430, binding = 2) readonly buffer Weights { float weights[]; };  // block^2 x cells
layout(std430, binding = 3) writeonly buffer Hist { float hist[]; };       // blocks x block_length

layout(push_constant) uniform Push {
  uint level_count;
  uint total_blocks;
  uint groups_x;
  uint cell_size;
  uint bins;
  float bins_per_radian;  // HogParams::BinsPerRadian: unsigned or signed orientation
} push;

const uint kMaxLength = 64u;  // 2x2 cells x 16 bins

uint Reflect(int i, int n) {  // BORDER_REFLECT_101 for one step outside [0, n)
  if (i < 0) return uint(min(-i, n - 1));
  if (i >= n) return uint(max(2 * n - 2 - i, 0));
  return uint(i);
}

// cv::fastAtan2 in degrees, [0, 360).
float FastAtanDegrees(float y, float x) {
  const float p1 = 0.9997878412794807 * 57.29577951308232;
  const float p3 = -0.3258083974640975 * 57.29577951308232;
  const float p5 = 0.1555786518463281 * 57.29577951308232;
  const float p7 = -0.04432655554792128 * 57.29577951308232;
  const float eps = 2.2204460492503131e-16;
  float ax = abs(x), ay = abs(y), a;
  if (ax >= ay) {
    float c = ay / (ax + eps), c2 = c * c;
    a = (((p7 * c2 + p5) * c2 + p3) * c2 + p1) * c;
  } else {
    float c = ax / (ay + eps), c2 = c * c;
    a = 90.0 - (((p7 * c2 + p5) * c2 + p3) * c2 + p1) * c;
  }
  if (x < 0.0) a = 180.0 - a;
  if (y < 0.0) a = 360.0 - a;
  return a;
}

void main() {
  const uint id = gl_GlobalInvocationID.y * push.groups_x * gl_WorkGroupSize.x + gl_GlobalInvocationID.x;
  if (id >= push.total_blocks) return;
  uint l = 0u;
  while (l + 1u < push.level_count && id >= levels[(l + 1u) * 10u + 5u]) ++l;
  const uint base = l * 10u;
  const int w = int(levels[base]), h = int(levels[base + 1u]);
  const uint image_offset = levels[base + 2u], blocks_x = levels[base + 3u];
  const uint local_id = id - levels[base + 5u];
  const int x0 = int((local_id % blocks_x) * push.cell_size), y0 = int((local_id / blocks_x) * push.cell_size);
  const uint b = 2u * push.cell_size, bins = push.bins, length = 4u * bins;
  const float angle_scale = push.bins_per_radian;
  const float deg_to_rad = 3.14159265358979 / 180.0;

  float acc[kMaxLength];
  for (uint k = 0u; k < length; ++k) acc[k] = 0.0;
  for (uint i = 0u; i < b; ++i) {
    const int y = y0 + int(i);
    const uint row = image_offset + uint(y) * uint(w);
    const uint prev = image_offset + Reflect(y - 1, h) * uint(w);
    const uint next = image_offset + Reflect(y + 1, h) * uint(w);
    for (uint j = 0u; j < b; ++j) {
      const int x = x0 + int(j);
      const float dx = image[row + Reflect(x + 1, w)] - image[row + Reflect(x - 1, w)];
      const float dy = image[next + uint(x)] - image[prev + uint(x)];
      const float mag = sqrt(dx * dx + dy * dy);
      float angle = FastAtanDegrees(dy, dx) * deg_to_rad * angle_scale - 0.5;
      int hidx = int(floor(angle));
      angle -= float(hidx);
      if (hidx < 0) hidx += int(bins);
      else if (hidx >= int(bins)) hidx -= int(bins);
      const uint h0 = uint(hidx), h1 = h0 + 1u < bins ? h0 + 1u : 0u;
      const float a0 = mag * (1.0 - angle), a1 = mag * angle;
      const uint wo = (i * b + j) * 4u;
      for (uint c = 0u; c < 4u; ++c) {
        acc[c * bins + h0] += a0 * weights[wo + c];
        acc[c * bins + h1] += a1 * weights[wo + c];
      }
    }
  }
  for (uint k = 0u; k < length; ++k) hist[id * length + k] = acc[k];
}
