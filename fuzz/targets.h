#pragma once

// The parsers of outside input, each as a fuzz target (docs/fuzzing.md). The same code runs under
// libFuzzer (fuzz/fuzz_main.cc, clang) and in the normal test suite (tests/fuzz, which replays
// fuzz/corpus and fuzz/regressions), so a regression input keeps being checked without clang.
//
// A target feeds one input to one or more entry points of the project's parsers (a file format
// can have several: a poses CSV is read by ParsePosesCsv and ParsePoseSites). For every entry
// point the input must either parse, or be refused with a handtrack::Error whose message is one
// line naming the file. Anything else is a bug: another exception type, a message without the
// file or on several lines, or (found by the sanitizers) a crash, an out-of-bounds access,
// undefined behaviour, a huge allocation or a hang.

#include <string>
#include <string_view>
#include <vector>

namespace handtrack::fuzz {

struct Entry {
  std::string_view name;  // the parser function, for messages
  // Parses `input` with the entry point; throws handtrack::Error when the parser refuses it.
  void (*parse)(std::string_view input);
  // What the message of every refusal must contain: the file or source name the parser was given.
  std::string (*subject)();
};

struct Target {
  std::string_view name;  // fuzz_<name> is the libFuzzer binary, fuzz/corpus/<name> its seeds
  std::vector<Entry> entries;
};

// Every target, in a fixed order.
const std::vector<Target>& Targets();

// nullptr when there is none of that name.
const Target* FindTarget(std::string_view name);

// What the entry points of a target made of one input.
struct Outcome {
  std::string problem;                // "" when each parsed the input or refused it properly
  int accepted = 0;                   // how many entry points parsed it
  std::vector<std::string> refusals;  // the handtrack::Error messages of the others
};

// Runs every entry point of `target` on `input`. The problem, when there is one, is a
// one-paragraph description of what went wrong.
Outcome CheckInput(const Target& target, std::string_view input);

}  // namespace handtrack::fuzz
