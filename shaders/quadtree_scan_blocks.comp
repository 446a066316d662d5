#version 450
// Quadtree image SoG, step 3 of 4: exclusive prefix sum of the per-workgroup leaf counts of step 2,
// in place, by ONE workgroup walking the blocks in chunks of its size; also writes the total
// (the number of Gaussians). Integer sums: exact and deterministic.

layout(local_size_x_id = 0) in;

layout(std430, binding = 0) buffer BlockSums { uint block_sums[]; };
layout(std430, binding = 1) writeonly buffer Count { uint count; };

layout(push_constant) uniform Push { uint block_count; } push;

shared uint scan[gl_WorkGroupSize.x];
shared uint carry;

void main() {
  const uint lid = gl_LocalInvocationID.x;
  if (lid == 0u) carry = 0u;
  barrier();
  for (uint start = 0u; start < push.block_count; start += gl_WorkGroupSize.x) {
    const uint b = start + lid;
    const uint value = b < push.block_count ? block_sums[b] : 0u;
    scan[lid] = value;
    barrier();
    for (uint d = 1u; d < gl_WorkGroupSize.x; d <<= 1u) {
      const uint add = lid >= d ? scan[lid - d] : 0u;
      barrier();
      scan[lid] += add;
      barrier();
    }
    if (b < push.block_count) block_sums[b] = carry + scan[lid] - value;
    barrier();
    if (lid == gl_WorkGroupSize.x - 1u) carry += scan[lid];
    barrier();
  }
  if (lid == 0u) count = carry;
}
