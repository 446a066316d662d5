#version 450
// The SoG similarity E_sim and its gradient for all cameras at once (Sridhar et al., ICCV 2013,
// Eq. 3-4; Stoll et al., ICCV 2011). Mirrors the double CPU reference in
// src/generative/sog_energy_cpu.cc; the host side is src/generative/sog_energy_vulkan.cc.
//
//   E_ij = d(c_i, c_j) 2π σi²σj²/S exp(-D²/S),  S = σi² + σj²,  D² = |μi - μj|²      (Eq. 4)
//   E_sim = Σ_cameras Σ_i min(Σ_j w_j E_ij, D_i E_ii),  E_ii = π σi²                  (Eq. 3)
//   (D_i: the colour clamp's factor, src/generative/sog_energy.h; 1 for the paper's clamp)
//   a background leaf b (sog_energy.h, background_weight w_b): -w_b Σ_j w_j G_bj, G the E of
//   Eq. 4 with d = 1, never clamped, not in E_self
//   unclamped i (Σ_j w_j E_ij < D_i E_ii): dE_ij/dμj = E_ij 2(μi - μj)/S,
//                                      dE_ij/dσj = E_ij (2/σj - 2σj/S + 2σj D²/S²)
//
// One shader, two dispatches (push.pass), both with fixed summation orders so that every run
// gives the same bits (no atomics):
//   pass 0: one workgroup per block of <= WG image Gaussians of one camera. First one invocation
//           per image Gaussian sums Σ_j w_j E_ij over the camera's model Gaussians, which decides
//           whether it is clamped; then one invocation per model Gaussian sums its gradient terms
//           over the unclamped image Gaussians, in their order, evaluating those pairs again.
//           Output: one row of partial sums per block: [min-term, E_ii, (dx, dy, dσ) per model
//           Gaussian]. (Before, every pair's gradient terms went to shared memory and were summed
//           there. On lavapipe that cost more than the pairs' arithmetic: of a tracked frame's
//           2.76 ms evaluation, leaving out the sums saved 0.93 ms, leaving out the arithmetic
//           0.58 ms. Evaluating the unclamped pairs twice instead: 2.24 ms.)
//   pass 1: one invocation per (camera, row slot) adds that camera's block rows in block order
//           with Kahan compensation. Output: one such row per camera.

layout(local_size_x_id = 0) in;

// Input, all in one buffer so that a frame needs one upload (uvec4 words, floats as their bits):
//   [0, num_blocks)                 blocks:  (camera, first image Gaussian, count, 0)
//   [num_blocks, +num_cameras)      cameras: (first block, block count, 0, 0)
//   model_offset + 3(c M + j), +1, +2   model Gaussian j in camera c:
//                                   (x_hi, y_hi, x_lo, y_lo), (σ, a, h_hi, s_hi),
//                                   (v_hi, h_lo, s_lo, v_lo); the mean and colour as two floats
//                                   hi + lo (the host has them in double), so that μi - μj and
//                                   c_i - c_j are accurate to the last bit of the difference
//                                   (image means and colours are floats already); a = w 2π σ²,
//                                   formed in double on the host (E_ij = a d σi²/S exp(-D²/S)),
//                                   0 for one that contributes nothing (invisible, σ <= 0)
//   image_offset + 2k, + 1          image Gaussian k (cameras concatenated): (x, y, σ², h), (s, v, D, b),
//                                   b = 0, or -w_b for a background leaf (its colour then unused)
layout(std430, binding = 0) readonly buffer Input { uvec4 words[]; };
layout(std430, binding = 1) buffer Partials { float partials[]; };  // num_blocks rows
layout(std430, binding = 2) writeonly buffer Result { float result[]; };  // num_cameras rows

layout(push_constant) uniform Push {
  uint pass;
  uint num_blocks;
  uint num_cameras;
  uint model_count;  // M, the same in every camera (the host pads with w = 0)
  uint groups_x;     // workgroups per row of the dispatch grid
  uint image_offset;
  uint model_offset;
  float inv_colour_radius;
  float hue_weight;
} push;

const float kPi = 3.14159265358979;
const uint WG = gl_WorkGroupSize.x;

shared uint flows[WG];         // 1 where the invocation's image Gaussian is not clamped
shared float energies[2u * WG];  // per image Gaussian: min(Σ_j w_j E_ij, D_i E_ii), then E_ii

uint RowStride() { return 2u + 3u * push.model_count; }

// Every value below is `precise`, so the compiler may neither fuse a multiply and an add nor
// reorder, and the CPU path (src/generative/sog_energy_simd.cc) performs the same IEEE operations
// in the same order. No fma(): lavapipe (Mesa 22.3) computes fma() as a multiply and an add, each
// rounded (measured), while a GPU fuses it; with explicit products and sums every device rounds
// alike wherever its arithmetic is IEEE. Divisions are reciprocals (1/x), which a driver cannot
// lower differently from a division a/b.

// Wendland phi_{3,1} of the HSV distance, as ColourSimilarity in colour_similarity.cc, for an
// image colour `a` and a model colour given as hi + lo. Near the edge of the support d = u^4 (4r+1)
// with u = 1 - r is ill-conditioned (a relative error of 4 δr / u), so u is formed as
// (1 - r²)/(1 + r), 1 - r² accumulated from 1 from an exactly wrapped difference.
float ColourSimilarity(vec3 a, vec3 b_hi, vec3 b_lo) {
  precise vec3 diff = (a - b_hi) - b_lo;
  diff.x -= roundEven(diff.x);  // hue: a fraction of a turn, wrapped into [-0.5, 0.5]
  precise float hue_scale = push.hue_weight * push.inv_colour_radius;
  diff *= vec3(hue_scale, push.inv_colour_radius, push.inv_colour_radius);
  precise float one_minus_r2 = 1.0 - diff.z * diff.z;
  one_minus_r2 = one_minus_r2 - diff.y * diff.y;
  one_minus_r2 = one_minus_r2 - diff.x * diff.x;
  if (one_minus_r2 <= 0.0) return 0.0;  // outside the support
  precise float r = sqrt((diff.x * diff.x + diff.y * diff.y) + diff.z * diff.z);
  precise float u = one_minus_r2 * (1.0 / (1.0 + r));
  precise float u2 = u * u;
  precise float d = (u2 * u2) * (4.0 * r + 1.0);
  return d;
}

// exp(-x) for x in [0, 87] to a few ulp, always a normal float. GLSL allows exp() an error of
// 3 + 2|x| ulp (lavapipe's uses all of it), too much for 1e-4 on gradients that are sums of many
// cancelling terms. Cody-Waite reduction x = n ln2 + r, |r| <= ln2/2 (ln 2 = hi + lo, n hi exact),
// then a degree-7 Taylor polynomial of exp(-r) (truncation error 0.35^8/8! < 6e-9), times 2^-n
// built from its exponent bits (n <= 126: a normal float).
float ExpNeg(float x) {
  precise float n = roundEven(x * 1.44269504);
  precise float r = (x - n * 0.693145751953125) - n * 1.42860677e-6;
  precise float p = 1.0 / 5040.0;
  p = p * -r + 1.0 / 720.0;
  p = p * -r + 1.0 / 120.0;
  p = p * -r + 1.0 / 24.0;
  p = p * -r + 1.0 / 6.0;
  p = p * -r + 0.5;
  p = p * -r + 1.0;
  p = p * -r + 1.0;
  precise float e = p * uintBitsToFloat(uint(127 - int(n)) << 23u);
  return e;
}

struct ImageG {
  vec2 mean;
  float sigma2;
  vec3 colour;
  float clamp_factor;  // D_i
  float background;    // 0, or -w_b for a background leaf: its colour term for every model Gaussian
};

// w_j E_ij, and its derivatives with respect to (x_j, y_j, σj) in `grad`.
float PairEnergy(ImageG g, uint camera, uint j, out vec3 grad) {
  grad = vec3(0.0);
  const uint at = push.model_offset + 3u * (camera * push.model_count + j);
  const vec4 mean = uintBitsToFloat(words[at]);
  const vec4 m = uintBitsToFloat(words[at + 1u]);  // (σ, a = w 2π σ², h, s)
  if (m.y == 0.0) return 0.0;
  precise vec2 e = (g.mean - mean.xy) - mean.zw;  // μi - μj
  precise float d2 = e.x * e.x + e.y * e.y;
  const float sigma = m.x;
  precise float sj2 = sigma * sigma;
  precise float s = g.sigma2 + sj2;
  precise float inv_s = 1.0 / s;
  // x = D²/S refined (exp(-x) turns an error in x into x times it): the rounding error of the sum
  // (Fast2Sum, exact when σi² >= σj²) and, in part, that of the quotient are corrected.
  // Measured: the shader's largest gradient error on the CPU-vs-GPU scenes with background leaves
  // 1.15e-4 -> 9.3e-5 (at this level the errors are a few float ulps of the largest component and
  // move with any change of rounding).
  precise float s_error = (g.sigma2 - s) + sj2;  // S ≈ s + s_error
  precise float x0 = d2 * inv_s;
  precise float x = x0 + ((d2 - x0 * s) - x0 * s_error) * inv_s;
  if (x > 87.0) return 0.0;  // exp(-87) ~ 2e-38: the smallest normal float
  const vec4 lo = uintBitsToFloat(words[at + 2u]);  // (v, h_lo, s_lo, v_lo)
  const float d = g.background != 0.0 ? g.background : ColourSimilarity(g.colour, vec3(m.zw, lo.x), lo.yzw);
  if (d == 0.0) return 0.0;
  precise float energy = ((m.y * d) * (g.sigma2 * inv_s)) * ExpNeg(x);
  // 2/σj - 2σj/S + 2σj D²/S² rearranged without cancellation: 2 (σi² + σj² D²/S) / (σj S).
  precise float sigma_factor = ((2.0 * (g.sigma2 + sj2 * x)) * inv_s) * (1.0 / sigma);
  precise vec3 terms3 = vec3(energy * ((2.0 * e.x) * inv_s), energy * ((2.0 * e.y) * inv_s), energy * sigma_factor);
  grad = terms3;
  return energy;
}

ImageG LoadImageGaussian(uint k) {
  const uint at = push.image_offset + 2u * k;
  const vec4 p = uintBitsToFloat(words[at]), q = uintBitsToFloat(words[at + 1u]);
  return ImageG(p.xy, p.z, vec3(p.w, q.x, q.y), q.z, q.w);
}

void BlockPartials(uint block) {
  const uvec4 b = words[block];
  const uint camera = b.x, t = gl_LocalInvocationID.x, row = block * RowStride();
  const bool in_block = t < b.z;
  precise float sum = 0.0;
  vec3 grad;
  ImageG g = ImageG(vec2(0.0), 0.0, vec3(0.0), 0.0, 0.0);
  if (in_block) {
    g = LoadImageGaussian(b.y + t);
    for (uint j = 0u; j < push.model_count; ++j) sum += PairEnergy(g, camera, j, grad);
  }
  const bool background = g.background != 0.0;
  precise float e_ii = background ? 0.0 : kPi * g.sigma2;
  precise float clamp = g.clamp_factor * e_ii;
  // Equality counts as clamped: min() takes D_i E_ii and no gradient flows (as the CPU reference).
  const bool passes = in_block && (background || sum < clamp);
  flows[t] = passes ? 1u : 0u;
  energies[t] = in_block ? (passes ? sum : clamp) : 0.0;
  energies[WG + t] = in_block ? e_ii : 0.0;
  barrier();
  for (uint j = t; j < push.model_count; j += WG) {
    precise vec3 total = vec3(0.0);
    for (uint u = 0u; u < b.z; ++u) {
      if (flows[u] == 0u) continue;
      PairEnergy(LoadImageGaussian(b.y + u), camera, j, grad);
      total += grad;
    }
    partials[row + 2u + 3u * j] = total.x;
    partials[row + 3u + 3u * j] = total.y;
    partials[row + 4u + 3u * j] = total.z;
  }
  if (t < 2u) {  // E_sim and E_self of the block: summed over all invocations
    precise float e = 0.0;
    for (uint u = 0u; u < WG; ++u) e += energies[t * WG + u];
    partials[row + t] = e;
  }
}

void CameraSums(uint k) {
  const uint stride = RowStride();
  const uint camera = k / stride, slot = k % stride;
  const uvec4 c = words[push.num_blocks + camera];
  precise float sum = 0.0, compensation = 0.0;  // Kahan: precise keeps the compiler from folding it
  for (uint block = c.x; block < c.x + c.y; ++block) {
    precise float y = partials[block * stride + slot] - compensation;
    precise float next = sum + y;
    compensation = (next - sum) - y;
    sum = next;
  }
  result[k] = sum;
}

void main() {
  const uint group = gl_WorkGroupID.y * push.groups_x + gl_WorkGroupID.x;
  if (push.pass == 0u) {
    if (group < push.num_blocks) BlockPartials(group);  // uniform per workgroup: barriers are safe
  } else {
    const uint k = group * WG + gl_LocalInvocationID.x;
    if (k < push.num_cameras * RowStride()) CameraSums(k);
  }
}
