# The thin Vulkan compute layer: Context (instance, device, queue), Buffer, Kernel, Sequence.
# Vulkan is loaded with dlopen at run time (VK_NO_PROTOTYPES), so the binary needs no loader to start.
add_library(handtrack_gpu STATIC vulkan_api.cc context.cc buffer.cc kernel.cc sequence.cc backend.cc)
target_compile_definitions(handtrack_gpu PUBLIC VK_NO_PROTOTYPES)
target_include_directories(handtrack_gpu PUBLIC ${Vulkan_INCLUDE_DIRS})
target_link_libraries(handtrack_gpu PUBLIC handtrack_common ${CMAKE_DL_LIBS})
