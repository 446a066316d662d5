#pragma once

#include <cstdint>
#include <initializer_list>
#include <span>
#include <string>
#include <vector>

#include "gpu/context.h"

namespace handtrack::gpu {

class Buffer;

// A compute shader ready to dispatch: its module, descriptor-set layout (storage buffers at
// bindings 0..n-1 of set 0), pipeline layout (one push-constant range), the pipeline with its
// specialisation constants, and one descriptor set.
struct KernelSpec {
  std::string name;                       // for timings and messages
  std::span<const uint32_t> spirv;        // SPIR-V words, embedded at build time
  uint32_t buffer_count = 0;              // storage buffers, bindings 0 .. buffer_count-1
  uint32_t push_constant_bytes = 0;       // <= 128 (the minimum every device guarantees)
  // Specialisation constants: constant_id i gets spec_constants[i]. The shaders take their
  // workgroup size from constant 0 (local_size_x_id = 0) so it can follow the device.
  std::vector<uint32_t> spec_constants;
  // Descriptor sets, each its own binding of the buffers: one dispatch chain per set can be
  // recorded into one command buffer (e.g. one per camera, submitted together).
  uint32_t descriptor_sets = 1;
};

class Kernel {
 public:
  Kernel(Context& context, const KernelSpec& spec);
  ~Kernel();
  Kernel(const Kernel&) = delete;
  Kernel& operator=(const Kernel&) = delete;

  // Points bindings 0..n-1 at `buffers` (whole buffers). Do not call while a submission that uses
  // this kernel is in flight.
  void Bind(std::initializer_list<const Buffer*> buffers) { Bind(0, buffers); }
  // The same for descriptor set `set` (< KernelSpec::descriptor_sets).
  void Bind(uint32_t set, std::initializer_list<const Buffer*> buffers);

  const std::string& name() const { return spec_name_; }
  uint32_t push_constant_bytes() const { return push_constant_bytes_; }
  VkPipeline pipeline() const { return pipeline_; }
  VkPipelineLayout layout() const { return layout_; }
  // Descriptor set `set` (VK_NULL_HANDLE for a kernel without buffers); an Error for a set the
  // kernel does not have.
  VkDescriptorSet descriptor_set(uint32_t set = 0) const;

 private:
  void Release();

  Context& context_;
  std::string spec_name_;
  uint32_t buffer_count_;
  uint32_t push_constant_bytes_;
  VkShaderModule module_ = VK_NULL_HANDLE;
  VkDescriptorSetLayout set_layout_ = VK_NULL_HANDLE;
  VkPipelineLayout layout_ = VK_NULL_HANDLE;
  VkPipeline pipeline_ = VK_NULL_HANDLE;
  VkDescriptorPool pool_ = VK_NULL_HANDLE;
  std::vector<VkDescriptorSet> sets_;
};

}  // namespace handtrack::gpu
