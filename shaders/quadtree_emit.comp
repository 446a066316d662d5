#version 450
// Quadtree image SoG, step 4 of 4: every kept leaf writes its Gaussian at its rank (block offset of
// step 3 + local offset of step 2), so the output keeps the pyramid's order (coarsest level first,
// raster order within a level) exactly as the CPU reference. Gaussian: 6 floats x, y, sigma, h,
// s, v (ImageGaussian); mean = centre of the square clipped to the image, sigma =
// sigma_per_size * its larger clipped side. A background leaf (keep = 2) writes -sigma and no
// colour: the host moves it to ImageSoG::background, keeping the order of each list.

layout(local_size_x_id = 0) in;

struct Level { uint grid_w, grid_h, offset, side; };

layout(std430, binding = 0) readonly buffer Levels { Level levels[]; };
layout(std430, binding = 1) readonly buffer Colour { float colour[]; };
layout(std430, binding = 2) readonly buffer Keep { uint keep[]; };
layout(std430, binding = 3) readonly buffer LocalOffset { uint local_offset[]; };
layout(std430, binding = 4) readonly buffer BlockOffsets { uint block_offsets[]; };
layout(std430, binding = 5) writeonly buffer Gaussians { float gaussians[]; };

layout(push_constant) uniform Push {
  uint total, level_count, width, height;
  float sigma_per_size;
} push;

void main() {
  // The same workgroup layout as quadtree_mark.comp: block = linear workgroup index.
  const uint group = gl_WorkGroupID.y * gl_NumWorkGroups.x + gl_WorkGroupID.x;
  const uint idx = group * gl_WorkGroupSize.x + gl_LocalInvocationID.x;
  if (idx >= push.total || keep[idx] == 0u) return;
  uint level = push.level_count - 1u;
  while (level > 0u && idx >= levels[level - 1u].offset) --level;
  const uint i = (idx - levels[level].offset) % levels[level].grid_w;
  const uint j = (idx - levels[level].offset) / levels[level].grid_w;
  const uint side = levels[level].side;
  const uint x0 = i * side, y0 = j * side;
  const uint x1 = min(x0 + side, push.width), y1 = min(y0 + side, push.height);
  const uint out_base = 6u * (block_offsets[group] + local_offset[idx]);
  precise float sigma = push.sigma_per_size * float(max(x1 - x0, y1 - y0));
  gaussians[out_base] = float(x0 + x1 - 1u) * 0.5;
  gaussians[out_base + 1u] = float(y0 + y1 - 1u) * 0.5;
  if (keep[idx] == 2u) {
    gaussians[out_base + 2u] = -sigma;
    gaussians[out_base + 3u] = 0.0;
    gaussians[out_base + 4u] = 0.0;
    gaussians[out_base + 5u] = 0.0;
    return;
  }
  gaussians[out_base + 2u] = sigma;
  gaussians[out_base + 3u] = colour[3u * idx];
  gaussians[out_base + 4u] = colour[3u * idx + 1u];
  gaussians[out_base + 5u] = colour[3u * idx + 2u];
}
