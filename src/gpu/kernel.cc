#include "gpu/kernel.h"

#include <algorithm>
#include <string>

#include "gpu/buffer.h"
#include "handtrack/error.h"

namespace handtrack::gpu {

Kernel::Kernel(Context& context, const KernelSpec& spec)
    : context_(context),
      spec_name_(spec.name),
      buffer_count_(spec.buffer_count),
      push_constant_bytes_(spec.push_constant_bytes) {
  if (spec.push_constant_bytes > context.properties().limits.maxPushConstantsSize) {
    throw Error("Vulkan: kernel " + spec.name + " needs more push-constant bytes than the device has");
  }
  const VulkanApi& vk = context.api();
  VkDevice dev = context.device();
  try {
    VkShaderModuleCreateInfo module{};
    module.sType = VK_STRUCTURE_TYPE_SHADER_MODULE_CREATE_INFO;
    module.codeSize = spec.spirv.size_bytes();
    module.pCode = spec.spirv.data();
    Check(vk.vkCreateShaderModule(dev, &module, nullptr, &module_), "vkCreateShaderModule");

    std::vector<VkDescriptorSetLayoutBinding> bindings(buffer_count_);
    for (uint32_t i = 0; i < buffer_count_; ++i) {
      bindings[i] = {i, VK_DESCRIPTOR_TYPE_STORAGE_BUFFER, 1, VK_SHADER_STAGE_COMPUTE_BIT, nullptr};
    }
    VkDescriptorSetLayoutCreateInfo set_layout{};
    set_layout.sType = VK_STRUCTURE_TYPE_DESCRIPTOR_SET_LAYOUT_CREATE_INFO;
    set_layout.bindingCount = buffer_count_;
    set_layout.pBindings = bindings.data();
    Check(vk.vkCreateDescriptorSetLayout(dev, &set_layout, nullptr, &set_layout_),
          "vkCreateDescriptorSetLayout");

    VkPushConstantRange push{VK_SHADER_STAGE_COMPUTE_BIT, 0, push_constant_bytes_};
    VkPipelineLayoutCreateInfo layout{};
    layout.sType = VK_STRUCTURE_TYPE_PIPELINE_LAYOUT_CREATE_INFO;
    layout.setLayoutCount = 1;
    layout.pSetLayouts = &set_layout_;
    layout.pushConstantRangeCount = push_constant_bytes_ > 0 ? 1 : 0;
    layout.pPushConstantRanges = &push;
    Check(vk.vkCreatePipelineLayout(dev, &layout, nullptr, &layout_), "vkCreatePipelineLayout");

    std::vector<VkSpecializationMapEntry> entries(spec.spec_constants.size());
    for (uint32_t i = 0; i < entries.size(); ++i) {
      entries[i] = {i, static_cast<uint32_t>(i * sizeof(uint32_t)), sizeof(uint32_t)};
    }
    VkSpecializationInfo specialization{static_cast<uint32_t>(entries.size()), entries.data(),
                                        spec.spec_constants.size() * sizeof(uint32_t),
                                        spec.spec_constants.data()};
    VkComputePipelineCreateInfo pipeline{};
    pipeline.sType = VK_STRUCTURE_TYPE_COMPUTE_PIPELINE_CREATE_INFO;
    pipeline.stage = {};
    pipeline.stage.sType = VK_STRUCTURE_TYPE_PIPELINE_SHADER_STAGE_CREATE_INFO;
    pipeline.stage.stage = VK_SHADER_STAGE_COMPUTE_BIT;
    pipeline.stage.module = module_;
    pipeline.stage.pName = "main";
    pipeline.stage.pSpecializationInfo = entries.empty() ? nullptr : &specialization;
    pipeline.layout = layout_;
    Check(vk.vkCreateComputePipelines(dev, VK_NULL_HANDLE, 1, &pipeline, nullptr, &pipeline_),
          ("vkCreateComputePipelines(" + spec.name + ")").c_str());

    if (buffer_count_ > 0) {
      const uint32_t count = std::max(1u, spec.descriptor_sets);
      VkDescriptorPoolSize size{VK_DESCRIPTOR_TYPE_STORAGE_BUFFER, buffer_count_ * count};
      VkDescriptorPoolCreateInfo pool{};
      pool.sType = VK_STRUCTURE_TYPE_DESCRIPTOR_POOL_CREATE_INFO;
      pool.maxSets = count;
      pool.poolSizeCount = 1;
      pool.pPoolSizes = &size;
      Check(vk.vkCreateDescriptorPool(dev, &pool, nullptr, &pool_), "vkCreateDescriptorPool");
      const std::vector<VkDescriptorSetLayout> layouts(count, set_layout_);
      VkDescriptorSetAllocateInfo alloc{};
      alloc.sType = VK_STRUCTURE_TYPE_DESCRIPTOR_SET_ALLOCATE_INFO;
      alloc.descriptorPool = pool_;
      alloc.descriptorSetCount = count;
      alloc.pSetLayouts = layouts.data();
      sets_.resize(count);
      Check(vk.vkAllocateDescriptorSets(dev, &alloc, sets_.data()), "vkAllocateDescriptorSets");
    }
  } catch (...) {
    Release();
    throw;
  }
}

Kernel::~Kernel() { Release(); }

void Kernel::Release() {
  const VulkanApi& vk = context_.api();
  VkDevice dev = context_.device();
  if (pool_ != VK_NULL_HANDLE) vk.vkDestroyDescriptorPool(dev, pool_, nullptr);
  if (pipeline_ != VK_NULL_HANDLE) vk.vkDestroyPipeline(dev, pipeline_, nullptr);
  if (layout_ != VK_NULL_HANDLE) vk.vkDestroyPipelineLayout(dev, layout_, nullptr);
  if (set_layout_ != VK_NULL_HANDLE) vk.vkDestroyDescriptorSetLayout(dev, set_layout_, nullptr);
  if (module_ != VK_NULL_HANDLE) vk.vkDestroyShaderModule(dev, module_, nullptr);
  pool_ = VK_NULL_HANDLE;
  pipeline_ = VK_NULL_HANDLE;
  layout_ = VK_NULL_HANDLE;
  set_layout_ = VK_NULL_HANDLE;
  module_ = VK_NULL_HANDLE;
}

VkDescriptorSet Kernel::descriptor_set(uint32_t set) const {
  if (buffer_count_ == 0) return VK_NULL_HANDLE;
  if (set >= sets_.size()) {
    throw Error("Vulkan: kernel " + spec_name_ + " has " + std::to_string(sets_.size()) +
                " descriptor sets, not set " + std::to_string(set));
  }
  return sets_[set];
}

void Kernel::Bind(uint32_t set, std::initializer_list<const Buffer*> buffers) {
  const VkDescriptorSet target = descriptor_set(set);
  if (buffers.size() != buffer_count_) {
    throw Error("Vulkan: kernel " + spec_name_ + " takes " + std::to_string(buffer_count_) +
                " buffers, got " + std::to_string(buffers.size()));
  }
  std::vector<VkDescriptorBufferInfo> infos;
  std::vector<VkWriteDescriptorSet> writes;
  infos.reserve(buffers.size());
  uint32_t binding = 0;
  for (const Buffer* b : buffers) {
    infos.push_back({b->handle(), 0, VK_WHOLE_SIZE});
    VkWriteDescriptorSet w{};
    w.sType = VK_STRUCTURE_TYPE_WRITE_DESCRIPTOR_SET;
    w.dstSet = target;
    w.dstBinding = binding++;
    w.descriptorCount = 1;
    w.descriptorType = VK_DESCRIPTOR_TYPE_STORAGE_BUFFER;
    w.pBufferInfo = &infos.back();
    writes.push_back(w);
  }
  context_.api().vkUpdateDescriptorSets(context_.device(), static_cast<uint32_t>(writes.size()),
                                        writes.data(), 0, nullptr);
}

}  // namespace handtrack::gpu
