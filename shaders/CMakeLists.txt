# Every compute shader of the pipeline, compiled to SPIR-V at build time and embedded as
# handtrack/shaders/<name>_spv.h (cmake/EmbedFiles.cmake).
handtrack_add_shaders(TARGET handtrack_shaders SOURCES
  hsv_from_bgr.comp
)
