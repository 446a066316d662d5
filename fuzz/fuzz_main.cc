// The libFuzzer entry point of one target (fuzz/targets.h); HANDTRACK_FUZZ_TARGET names it.
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <string>
#include <string_view>

#include "targets.h"

namespace {

const handtrack::fuzz::Target& TheTarget() {
  static const handtrack::fuzz::Target* target = [] {
    const handtrack::fuzz::Target* t = handtrack::fuzz::FindTarget(HANDTRACK_FUZZ_TARGET);
    if (t == nullptr) {
      std::fprintf(stderr, "no fuzz target named '%s'\n", HANDTRACK_FUZZ_TARGET);
      std::abort();
    }
    return t;
  }();
  return *target;
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string_view input(reinterpret_cast<const char*>(data), size);
  const std::string problem = handtrack::fuzz::CheckInput(TheTarget(), input).problem;
  if (!problem.empty()) {
    // abort() makes libFuzzer save the input as crash-<sha1> and fail the run.
    std::fprintf(stderr, "fuzz_%s: %s\n", HANDTRACK_FUZZ_TARGET, problem.c_str());
    std::abort();
  }
  return 0;
}
