// Replays the fuzz seed corpus and the regression inputs (fuzz/corpus, fuzz/regressions) through
// the same parser entry points as the libFuzzer targets (fuzz/targets.h), so that every input a
// fuzzer once crashed on stays checked in the normal build, without clang.
#include <gtest/gtest.h>

#include <algorithm>
#include <filesystem>
#include <fstream>
#include <set>
#include <sstream>
#include <string>
#include <vector>

#include "fuzz/targets.h"

namespace handtrack::fuzz {
namespace {

namespace fs = std::filesystem;

const fs::path kFuzzDir = fs::path(HANDTRACK_SOURCE_DIR) / "fuzz";

std::string ReadBytes(const fs::path& path) {
  std::ifstream in(path, std::ios::binary);
  std::ostringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

// The files of fuzz/<kind>/<target>, sorted; none when the folder does not exist.
std::vector<fs::path> Inputs(const std::string& kind, std::string_view target) {
  std::vector<fs::path> files;
  const fs::path dir = kFuzzDir / kind / std::string(target);
  if (!fs::is_directory(dir)) return files;
  for (const auto& entry : fs::directory_iterator(dir)) {
    if (entry.is_regular_file()) files.push_back(entry.path());
  }
  std::sort(files.begin(), files.end());
  return files;
}

// Every folder of fuzz/corpus and fuzz/regressions is a target's: a misnamed folder would
// otherwise never be replayed.
TEST(FuzzCorpus, EveryFolderBelongsToATarget) {
  std::set<std::string> names;
  for (const Target& t : Targets()) names.insert(std::string(t.name));
  for (const char* kind : {"corpus", "regressions"}) {
    if (!fs::is_directory(kFuzzDir / kind)) continue;
    for (const auto& entry : fs::directory_iterator(kFuzzDir / kind)) {
      EXPECT_TRUE(names.count(entry.path().filename().string()))
          << entry.path() << " is not named after a target of fuzz/targets.cc";
    }
  }
}

class FuzzTarget : public ::testing::TestWithParam<const Target*> {};

// The seeds are real inputs: each one parses with at least one entry point of its target (a
// seed every parser refuses would start the fuzzer at the first check instead of the deep ones),
// and is otherwise refused properly.
TEST_P(FuzzTarget, SeedsAreValidInputs) {
  const Target& target = *GetParam();
  const std::vector<fs::path> seeds = Inputs("corpus", target.name);
  ASSERT_FALSE(seeds.empty()) << "no seeds in fuzz/corpus/" << target.name;
  for (const fs::path& seed : seeds) {
    const Outcome outcome = CheckInput(target, ReadBytes(seed));
    EXPECT_EQ(outcome.problem, "") << seed;
    EXPECT_GE(outcome.accepted, 1) << seed << ": no entry point of target " << target.name
                                   << " parses it: " << ::testing::PrintToString(outcome.refusals);
  }
}

// Every input that once crashed a fuzzer (or broke the handtrack::Error contract) is now parsed
// or refused with a one-line handtrack::Error naming the file.
TEST_P(FuzzTarget, RegressionsParseOrAreRefused) {
  const Target& target = *GetParam();
  for (const fs::path& input : Inputs("regressions", target.name)) {
    EXPECT_EQ(CheckInput(target, ReadBytes(input)).problem, "") << input;
  }
}

// The contract itself: a truncated input is refused with a message naming the source, by every
// entry point (the empty input is the smallest truncation).
TEST_P(FuzzTarget, EmptyInputIsRefused) {
  const Target& target = *GetParam();
  const Outcome outcome = CheckInput(target, "");
  EXPECT_EQ(outcome.problem, "");
  EXPECT_EQ(outcome.accepted, 0) << "an empty file was accepted by target " << target.name;
  EXPECT_EQ(outcome.refusals.size(), target.entries.size());
}

std::vector<const Target*> AllTargets() {
  std::vector<const Target*> out;
  for (const Target& t : Targets()) out.push_back(&t);
  return out;
}

INSTANTIATE_TEST_SUITE_P(Parsers, FuzzTarget, ::testing::ValuesIn(AllTargets()),
                         [](const ::testing::TestParamInfo<const Target*>& info) {
                           return std::string(info.param->name);
                         });

}  // namespace
}  // namespace handtrack::fuzz
