# Writes the text file ${IN} as a std::string_view into the C++ header ${HDR}.
file(READ ${IN} hex HEX)
string(REGEX REPLACE "(..)" "'\\\\x\\1'," chars "${hex}")
file(WRITE ${HDR} "// Generated from ${IN}; do not edit.\n#pragma once\n#include <string_view>\n"
  "namespace handtrack::embedded {\ninline constexpr char ${NAME}_chars[] = {${chars} 0};\n"
  "inline constexpr std::string_view ${NAME}{${NAME}_chars, sizeof(${NAME}_chars) - 1};\n}\n")
