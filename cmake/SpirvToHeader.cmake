# Writes the SPIR-V binary ${SPV} as a uint32_t array into the C++ header ${HDR}.
file(READ ${SPV} hex HEX)
string(LENGTH "${hex}" n)
math(EXPR rem "${n} % 8")
if(NOT rem EQUAL 0)
  message(FATAL_ERROR "${SPV}: size is not a multiple of 4 bytes")
endif()
# SPIR-V words are little endian on disk: reverse the byte order of every 8-hex-digit group.
string(REGEX REPLACE "(..)(..)(..)(..)" "0x\\4\\3\\2\\1u," words "${hex}")
string(REGEX REPLACE "((0x[0-9a-f]+u,){8})" "\\1\n  " words "${words}")
file(WRITE ${HDR} "// Generated from ${SPV}; do not edit.\n#pragma once\n#include <cstdint>\n"
  "namespace handtrack::shaders {\ninline constexpr uint32_t ${NAME}_spv[] = {\n  ${words}\n};\n}\n")
