# Build-time embedding of GLSL compute shaders (as SPIR-V) and of the default config files, so the
# handtrack binary runs from any directory without looking for files next to it.

# handtrack_add_shaders(TARGET <lib> SOURCES a.comp b.comp ...)
# Compiles each shader with glslangValidator for Vulkan 1.1 and generates <name>_spv.h holding
#   inline constexpr uint32_t <name>_spv[] = {...};
# in namespace handtrack::shaders, where <name> is the file name without extension. A compile error
# in a shader fails the build, never the first dispatch.
function(handtrack_add_shaders)
  cmake_parse_arguments(ARG "" "TARGET" "SOURCES" ${ARGN})
  set(out_dir ${CMAKE_CURRENT_BINARY_DIR}/include/handtrack/shaders)
  file(MAKE_DIRECTORY ${out_dir})
  set(headers)
  foreach(src ${ARG_SOURCES})
    get_filename_component(name ${src} NAME_WE)
    set(abs ${CMAKE_CURRENT_SOURCE_DIR}/${src})
    set(spv ${CMAKE_CURRENT_BINARY_DIR}/${name}.spv)
    set(hdr ${out_dir}/${name}_spv.h)
    add_custom_command(
      OUTPUT ${hdr}
      COMMAND ${Vulkan_GLSLANG_VALIDATOR_EXECUTABLE} --quiet --target-env vulkan1.1 -V ${abs} -o ${spv}
      COMMAND ${CMAKE_COMMAND} -DSPV=${spv} -DHDR=${hdr} -DNAME=${name}
              -P ${PROJECT_SOURCE_DIR}/cmake/SpirvToHeader.cmake
      DEPENDS ${abs} ${PROJECT_SOURCE_DIR}/cmake/SpirvToHeader.cmake
      COMMENT "Compiling shader ${src}"
      VERBATIM)
    list(APPEND headers ${hdr})
  endforeach()
  add_custom_target(${ARG_TARGET}_spirv DEPENDS ${headers})
  add_library(${ARG_TARGET} INTERFACE)
  add_dependencies(${ARG_TARGET} ${ARG_TARGET}_spirv)
  target_include_directories(${ARG_TARGET} INTERFACE ${CMAKE_CURRENT_BINARY_DIR}/include)
endfunction()

# handtrack_embed_text(TARGET <lib> FILES a.yaml ...)
# Generates <name>.h with `inline constexpr std::string_view <name>` (name: the file name with
# dots replaced by underscores) in namespace handtrack::embedded.
function(handtrack_embed_text)
  cmake_parse_arguments(ARG "" "TARGET" "FILES" ${ARGN})
  set(out_dir ${CMAKE_CURRENT_BINARY_DIR}/include/handtrack/embedded)
  file(MAKE_DIRECTORY ${out_dir})
  set(headers)
  foreach(f ${ARG_FILES})
    get_filename_component(fname ${f} NAME)
    string(REPLACE "." "_" name ${fname})
    string(REPLACE "-" "_" name ${name})
    set(abs ${CMAKE_CURRENT_SOURCE_DIR}/${f})
    set(hdr ${out_dir}/${name}.h)
    add_custom_command(
      OUTPUT ${hdr}
      COMMAND ${CMAKE_COMMAND} -DIN=${abs} -DHDR=${hdr} -DNAME=${name}
              -P ${PROJECT_SOURCE_DIR}/cmake/TextToHeader.cmake
      DEPENDS ${abs} ${PROJECT_SOURCE_DIR}/cmake/TextToHeader.cmake
      COMMENT "Embedding ${f}"
      VERBATIM)
    list(APPEND headers ${hdr})
  endforeach()
  add_custom_target(${ARG_TARGET}_text DEPENDS ${headers})
  add_library(${ARG_TARGET} INTERFACE)
  add_dependencies(${ARG_TARGET} ${ARG_TARGET}_text)
  target_include_directories(${ARG_TARGET} INTERFACE ${CMAKE_CURRENT_BINARY_DIR}/include)
endfunction()
