#include "gpu/sequence.h"

#include "gpu/buffer.h"
#include "gpu/kernel.h"
#include "handtrack/error.h"

namespace handtrack::gpu {
namespace {

void MemoryBarrier(const VulkanApi& vk, VkCommandBuffer cmd, VkPipelineStageFlags src_stage,
                   VkAccessFlags src_access, VkPipelineStageFlags dst_stage,
                   VkAccessFlags dst_access) {
  VkMemoryBarrier barrier{};
  barrier.sType = VK_STRUCTURE_TYPE_MEMORY_BARRIER;
  barrier.srcAccessMask = src_access;
  barrier.dstAccessMask = dst_access;
  vk.vkCmdPipelineBarrier(cmd, src_stage, dst_stage, 0, 1, &barrier, 0, nullptr, 0, nullptr);
}

}  // namespace

Sequence::Sequence(Context& context, uint32_t max_dispatches)
    : context_(context), max_dispatches_(max_dispatches) {
  const VulkanApi& vk = context.api();
  VkCommandBufferAllocateInfo alloc{};
  alloc.sType = VK_STRUCTURE_TYPE_COMMAND_BUFFER_ALLOCATE_INFO;
  alloc.commandPool = context.command_pool();
  alloc.level = VK_COMMAND_BUFFER_LEVEL_PRIMARY;
  alloc.commandBufferCount = 1;
  Check(vk.vkAllocateCommandBuffers(context.device(), &alloc, &commands_), "vkAllocateCommandBuffers");
  if (context.has_timestamps()) {
    VkQueryPoolCreateInfo pool{};
    pool.sType = VK_STRUCTURE_TYPE_QUERY_POOL_CREATE_INFO;
    pool.queryType = VK_QUERY_TYPE_TIMESTAMP;
    pool.queryCount = 2 * max_dispatches_;
    const VkResult r = vk.vkCreateQueryPool(context.device(), &pool, nullptr, &queries_);
    if (r != VK_SUCCESS) {
      vk.vkFreeCommandBuffers(context.device(), context.command_pool(), 1, &commands_);
      Check(r, "vkCreateQueryPool");
    }
  }
}

Sequence::~Sequence() {
  const VulkanApi& vk = context_.api();
  if (queries_ != VK_NULL_HANDLE) vk.vkDestroyQueryPool(context_.device(), queries_, nullptr);
  vk.vkFreeCommandBuffers(context_.device(), context_.command_pool(), 1, &commands_);
}

void Sequence::Begin() {
  const VulkanApi& vk = context_.api();
  VkCommandBufferBeginInfo begin{};
  begin.sType = VK_STRUCTURE_TYPE_COMMAND_BUFFER_BEGIN_INFO;
  Check(vk.vkBeginCommandBuffer(commands_, &begin), "vkBeginCommandBuffer");
  if (queries_ != VK_NULL_HANDLE) vk.vkCmdResetQueryPool(commands_, queries_, 0, 2 * max_dispatches_);
  names_.clear();
  recording_ = true;
  recorded_ = false;
  ran_ = false;
}

void Sequence::Dispatch(const Kernel& kernel, uint32_t groups_x, uint32_t groups_y,
                        uint32_t groups_z, const void* push, uint32_t push_bytes, uint32_t descriptor_set) {
  if (!recording_) throw Error("Vulkan: Sequence::Dispatch outside Begin/End");
  if (push_bytes != kernel.push_constant_bytes()) {
    throw Error("Vulkan: kernel " + kernel.name() + " expects " +
                std::to_string(kernel.push_constant_bytes()) + " push-constant bytes, got " +
                std::to_string(push_bytes));
  }
  if (names_.size() >= max_dispatches_) throw Error("Vulkan: too many dispatches in one sequence");
  const VulkanApi& vk = context_.api();
  const uint32_t q = static_cast<uint32_t>(2 * names_.size());
  if (queries_ != VK_NULL_HANDLE) {
    vk.vkCmdWriteTimestamp(commands_, VK_PIPELINE_STAGE_TOP_OF_PIPE_BIT, queries_, q);
  }
  vk.vkCmdBindPipeline(commands_, VK_PIPELINE_BIND_POINT_COMPUTE, kernel.pipeline());
  const VkDescriptorSet set = kernel.descriptor_set(descriptor_set);
  if (set != VK_NULL_HANDLE) {
    vk.vkCmdBindDescriptorSets(commands_, VK_PIPELINE_BIND_POINT_COMPUTE, kernel.layout(), 0, 1,
                               &set, 0, nullptr);
  }
  if (push_bytes > 0) {
    vk.vkCmdPushConstants(commands_, kernel.layout(), VK_SHADER_STAGE_COMPUTE_BIT, 0, push_bytes, push);
  }
  if (groups_x > 0 && groups_y > 0 && groups_z > 0) vk.vkCmdDispatch(commands_, groups_x, groups_y, groups_z);
  if (queries_ != VK_NULL_HANDLE) {
    vk.vkCmdWriteTimestamp(commands_, VK_PIPELINE_STAGE_BOTTOM_OF_PIPE_BIT, queries_, q + 1);
  }
  names_.push_back(kernel.name());
}

void Sequence::Barrier() {
  MemoryBarrier(context_.api(), commands_, VK_PIPELINE_STAGE_COMPUTE_SHADER_BIT,
                VK_ACCESS_SHADER_WRITE_BIT, VK_PIPELINE_STAGE_COMPUTE_SHADER_BIT,
                VK_ACCESS_SHADER_READ_BIT | VK_ACCESS_SHADER_WRITE_BIT);
}

void Sequence::Fill(const Buffer& buffer, uint32_t value) {
  const VulkanApi& vk = context_.api();
  vk.vkCmdFillBuffer(commands_, buffer.handle(), 0, VK_WHOLE_SIZE, value);
  MemoryBarrier(vk, commands_, VK_PIPELINE_STAGE_TRANSFER_BIT, VK_ACCESS_TRANSFER_WRITE_BIT,
                VK_PIPELINE_STAGE_COMPUTE_SHADER_BIT, VK_ACCESS_SHADER_READ_BIT | VK_ACCESS_SHADER_WRITE_BIT);
}

void Sequence::End() {
  const VulkanApi& vk = context_.api();
  MemoryBarrier(vk, commands_, VK_PIPELINE_STAGE_COMPUTE_SHADER_BIT, VK_ACCESS_SHADER_WRITE_BIT,
                VK_PIPELINE_STAGE_TRANSFER_BIT | VK_PIPELINE_STAGE_HOST_BIT,
                VK_ACCESS_TRANSFER_READ_BIT | VK_ACCESS_HOST_READ_BIT);
  Check(vk.vkEndCommandBuffer(commands_), "vkEndCommandBuffer");
  recording_ = false;
  recorded_ = true;
}

void Sequence::Run() {
  if (!recorded_) throw Error("Vulkan: Sequence::Run before End");
  context_.SubmitAndWait(commands_);
  ran_ = true;
}

std::vector<KernelTiming> Sequence::Timings() const {
  std::vector<KernelTiming> out;
  if (queries_ == VK_NULL_HANDLE || !ran_ || names_.empty()) return out;
  std::vector<uint64_t> ticks(2 * names_.size());
  Check(context_.api().vkGetQueryPoolResults(
            context_.device(), queries_, 0, static_cast<uint32_t>(ticks.size()),
            ticks.size() * sizeof(uint64_t), ticks.data(), sizeof(uint64_t),
            VK_QUERY_RESULT_64_BIT | VK_QUERY_RESULT_WAIT_BIT),
        "vkGetQueryPoolResults");
  const double ns_per_tick = context_.timestamp_period_ns();
  for (size_t i = 0; i < names_.size(); ++i) {
    const double ns = static_cast<double>(ticks[2 * i + 1] - ticks[2 * i]) * ns_per_tick;
    out.push_back({names_[i], ns * 1e-6});
  }
  return out;
}

}  // namespace handtrack::gpu
