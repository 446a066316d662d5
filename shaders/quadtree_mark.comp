#version 450
// Quadtree image SoG, step 2 of 4: which squares become Gaussians, and a workgroup-local prefix
// sum of that choice (so that step 4 can write them compactly, in the array's order).
// A square is a leaf when it is homogeneous (or of the finest level) and no strict ancestor is:
// the top-down recursion stops at the first homogeneous square (image_sog_cpu.cc). Every leaf is
// written: keep = 1 for an image Gaussian, 2 for a background leaf (the background image has the
// same colour over it). Mirrors image_sog_cpu.cc.
//
// One invocation per square of the whole pyramid (coarsest level first, raster order within a
// level); the linear index runs over a 2D grid of workgroups.

layout(local_size_x_id = 0) in;

struct Level { uint grid_w, grid_h, offset, side; };

layout(std430, binding = 0) readonly buffer Stats { float stats[]; };
layout(std430, binding = 1) readonly buffer HomogeneousFlags { uint homogeneous[]; };
layout(std430, binding = 2) readonly buffer Levels { Level levels[]; };
layout(std430, binding = 3) writeonly buffer Colour { float colour[]; };
layout(std430, binding = 4) writeonly buffer Keep { uint keep[]; };
layout(std430, binding = 5) writeonly buffer LocalOffset { uint local_offset[]; };
layout(std430, binding = 6) writeonly buffer BlockSums { uint block_sums[]; };

layout(push_constant) uniform Push {
  uint total, level_count, width, height;
  uint use_background;
  float hue_weight, background2;
} push;

const uint kStatCount = 10u;
shared uint scan[gl_WorkGroupSize.x];

// atan(r) / 2π for r in [0, 1] (AtanTurns01 in image_sog_cpu.cc).
float AtanTurns01(float r_in) {
  precise float r = r_in;
  float offset = 0.0;
  if (r > 0.414213568) {
    precise float inv = 1.0 / (r + 1.0);
    r = (r - 1.0) * inv;
    offset = 0.125;
  }
  precise float z = r * r;
  precise float p = r * (1.0 + z * (-0.333333343 + z * (0.200000003 + z * (-0.142857149 +
                    z * (0.111111112 + z * (-0.0909090936 + z * (0.0769230798 + z * -0.0666666701)))))));
  precise float turns = offset + p * 0.159154937;
  return turns;
}

float MeanHue(float sx, float sy) {
  const float ax = abs(sx), ay = abs(sy);
  const float mx = max(ax, ay), mn = min(ax, ay);
  if (mx == 0.0) return 0.0;
  precise float inv = 1.0 / mx;
  precise float ratio = mn * inv;
  precise float a = AtanTurns01(ratio);
  if (ay > ax) a = 0.25 - a;
  if (sx < 0.0) a = 0.5 - a;
  if (sy < 0.0) a = -a;
  if (a < 0.0) a += 1.0;
  if (a >= 1.0) a -= 1.0;
  return a;
}

vec3 MeanColour(uint base, float n) {
  precise float inv_n = 1.0 / n;
  precise float s = stats[base + 2u] * inv_n;
  precise float v = stats[base + 3u] * inv_n;
  return vec3(MeanHue(stats[base], stats[base + 1u]), s, v);
}

bool MatchesBackground(vec3 a, vec3 b) {
  precise float dh = a.x - b.x;
  if (dh > 0.5) dh -= 1.0;
  if (dh < -0.5) dh += 1.0;
  precise float x = push.hue_weight * dh;
  precise float y = a.y - b.y;
  precise float z = a.z - b.z;
  precise float d2 = x * x + y * y + z * z;
  return d2 < push.background2;
}

// Level of the square at array index idx (levels are stored coarsest first).
uint LevelOf(uint idx) {
  uint l = push.level_count - 1u;
  while (l > 0u && idx >= levels[l - 1u].offset) --l;
  return l;
}

uint Decide(uint idx) {
  if (idx >= push.total) return 0u;
  const uint level = LevelOf(idx);
  const Level lv = levels[level];
  uint i = (idx - lv.offset) % lv.grid_w, j = (idx - lv.offset) / lv.grid_w;
  if (level > 0u && homogeneous[idx] == 0u) return 0u;
  const uint x0 = i * lv.side, y0 = j * lv.side;
  const uint x1 = min(x0 + lv.side, push.width), y1 = min(y0 + lv.side, push.height);
  for (uint l = level + 1u; l < push.level_count; ++l) {
    i >>= 1u;
    j >>= 1u;
    if (homogeneous[levels[l].offset + j * levels[l].grid_w + i] != 0u) return 0u;
  }
  const float n = float((x1 - x0) * (y1 - y0));
  const uint base = idx * kStatCount;
  const vec3 c = MeanColour(base, n);
  if (push.use_background != 0u && MatchesBackground(c, MeanColour(base + 6u, n))) return 2u;
  colour[3u * idx] = c.x;
  colour[3u * idx + 1u] = c.y;
  colour[3u * idx + 2u] = c.z;
  return 1u;
}

void main() {
  const uint group = gl_WorkGroupID.y * gl_NumWorkGroups.x + gl_WorkGroupID.x;
  const uint lid = gl_LocalInvocationID.x;
  const uint idx = group * gl_WorkGroupSize.x + lid;
  const uint kind = Decide(idx);
  if (idx < push.total) keep[idx] = kind;
  const uint flag = kind != 0u ? 1u : 0u;

  // Inclusive Hillis-Steele scan of the flags in shared memory (integers: exact, any order).
  scan[lid] = flag;
  barrier();
  for (uint d = 1u; d < gl_WorkGroupSize.x; d <<= 1u) {
    const uint add = lid >= d ? scan[lid - d] : 0u;
    barrier();
    scan[lid] += add;
    barrier();
  }
  if (idx < push.total) local_offset[idx] = scan[lid] - flag;
  if (lid == gl_WorkGroupSize.x - 1u) block_sums[group] = scan[lid];
}
