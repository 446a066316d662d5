#version 450
// Sliding-window linear-SVM scores on normalised HOG blocks, every window of every pyramid level
// (Sridhar et al., ICCV 2013, Section 5.3): one invocation per window,
// score = bias + sum over the window's blocks (descriptor order: block x outer, y inner) of w . h.
// Mirrors CpuHogScorer::WindowScores in src/discriminative/hog_cpu.cc (same order of summation).
layout(local_size_x_id = 0) in;

// Per level, 10 uints: width, height, image offset, blocks_x, blocks_y, first block, windows_x,
// windows_y, first window, 0 (as hog_cells.comp).
layout(std430, binding = 0) readonly buffer Levels { uint levels[]; };
layout(std430, binding = 1) readonly buffer Hist { float hist[]; };
layout(std430, binding = 2) readonly buffer Svm { float svm[]; };  // weights, then the bias
layout(std430, binding = 3) writeonly buffer Scores { float scores[]; };

layout(push_constant) uniform Push {
  uint level_count;
  uint total_windows;
  uint groups_x;
  uint block_length;             // block length
  uint blocks_per_window;  // per side
} push;

void main() {
  const uint id = gl_GlobalInvocationID.y * push.groups_x * gl_WorkGroupSize.x + gl_GlobalInvocationID.x;
  if (id >= push.total_windows) return;
  uint l = 0u;
  while (l + 1u < push.level_count && id >= levels[(l + 1u) * 10u + 8u]) ++l;
  const uint base = l * 10u;
  const uint blocks_x = levels[base + 3u], first_block = levels[base + 5u];
  const uint windows_x = levels[base + 6u];
  const uint local_id = id - levels[base + 8u];
  const uint wx = local_id % windows_x, wy = local_id / windows_x;
  const uint nb = push.blocks_per_window, len = push.block_length;
  float score = svm[nb * nb * len];
  for (uint bx = 0u; bx < nb; ++bx) {
    for (uint by = 0u; by < nb; ++by) {
      const uint h = (first_block + (wy + by) * blocks_x + (wx + bx)) * len;
      const uint w = (bx * nb + by) * len;
      float s = 0.0;
      for (uint i = 0u; i < len; ++i) s += svm[w + i] * hist[h + i];
      score += s;
    }
  }
  scores[id] = score;
}
