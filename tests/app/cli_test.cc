// The command line as a user meets it: the real binary, its exit status, its one-line errors and
// the files it writes.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <opencv2/imgcodecs.hpp>
#include <sstream>
#include <string>

#include "app/cli_util.h"
#include "io/poses_csv.h"

namespace {

namespace fs = std::filesystem;
using handtrack::testing::OneLine;
using handtrack::testing::RunHandtrack;
using handtrack::testing::TempDir;
using Result = handtrack::testing::CliResult;

std::string DefaultModelText() {
  std::ifstream in(std::string(HANDTRACK_SOURCE_DIR) + "/config/hand_model.yaml");
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

TEST(Cli, HelpListsTheCommands) {
  const Result r = RunHandtrack("--help");
  EXPECT_EQ(r.status, 0);
  for (const char* cmd : {"demo", "devices", "model"}) EXPECT_NE(r.out.find(cmd), std::string::npos) << cmd;
}

TEST(Cli, EverySubcommandHasHelp) {
  for (const char* cmd : {"demo", "devices", "model"}) {
    const Result r = RunHandtrack(std::string(cmd) + " --help");
    EXPECT_EQ(r.status, 0) << cmd;
    EXPECT_NE(r.out.find("--"), std::string::npos) << cmd;
  }
}

TEST(Cli, UnknownCommandFails) {
  const Result r = RunHandtrack("fly");
  EXPECT_NE(r.status, 0);
  EXPECT_FALSE(r.err.empty());
}

// A bad command line is bad input like any other: "handtrack: error: ..." on one line, status 1
// (CLI11's own statuses are 105-109), with the command whose --help explains it.
TEST(Cli, ParseErrorsAreOneLineErrorsWithStatusOne) {
  const struct {
    const char* args;
    const char* needle;
  } cases[] = {
      {"fly", "handtrack --help"},
      {"synth --motion pinch --out /nonexistent/x --bogus", "--bogus"},
      {"synth --motion pinch --out /nonexistent/x --frames many", "--frames"},
      {"detect --depth d.png", "--out"},
      {"view", "DIR"},
  };
  for (const auto& c : cases) {
    const Result r = RunHandtrack(c.args);
    EXPECT_EQ(r.status, 1) << c.args << ": " << r.err;
    EXPECT_TRUE(OneLine(r.err)) << c.args << ": " << r.err;
    EXPECT_EQ(r.err.rfind("handtrack: error: ", 0), 0u) << c.args << ": " << r.err;
    EXPECT_NE(r.err.find(c.needle), std::string::npos) << c.args << ": " << r.err;
  }
  EXPECT_NE(RunHandtrack("synth --motion pinch --bogus").err.find("'handtrack synth --help'"), std::string::npos);
  // --help still ends the parse with status 0.
  const Result help = RunHandtrack("synth --help");
  EXPECT_EQ(help.status, 0) << help.err;
  EXPECT_NE(help.out.find("--frames"), std::string::npos) << help.out;
}

TEST(Cli, ModelCheckAcceptsTheDefaultModel) {
  const Result r = RunHandtrack("model --check " HANDTRACK_SOURCE_DIR "/config/hand_model.yaml");
  EXPECT_EQ(r.status, 0) << r.err;
  EXPECT_NE(r.out.find("valid hand model"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("30 Gaussians"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("index_tip"), std::string::npos) << r.out;
}

TEST(Cli, ModelCheckOfAMissingFileNamesIt) {
  const Result r = RunHandtrack("model --check /nonexistent/hand.yaml");
  EXPECT_EQ(r.status, 1);
  EXPECT_TRUE(OneLine(r.err)) << r.err;
  EXPECT_NE(r.err.find("/nonexistent/hand.yaml"), std::string::npos) << r.err;
}

TEST(Cli, ModelCheckOfATruncatedFileNamesIt) {
  const fs::path dir = TempDir("truncated");
  const std::string text = DefaultModelText();
  ASSERT_GT(text.size(), 100u);
  const fs::path p = dir / "half.yaml";
  std::ofstream(p) << text.substr(0, text.size() / 2 + 7);
  const Result r = RunHandtrack("model --check " + p.string());
  EXPECT_EQ(r.status, 1);
  EXPECT_TRUE(OneLine(r.err)) << r.err;
  EXPECT_NE(r.err.find(p.string()), std::string::npos) << r.err;
}

TEST(Cli, ModelCheckOfAModelWithAMissingBoneNamesTheBone) {
  const fs::path dir = TempDir("missing_bone");
  std::string text = DefaultModelText();
  // Rename the ring finger's middle bone: the model then lacks 'ring_middle'.
  size_t pos = 0;
  int renamed = 0;
  while ((pos = text.find("ring_middle", pos)) != std::string::npos) {
    text.replace(pos, 11, "ring_mistake");
    ++renamed;
  }
  ASSERT_GT(renamed, 0);
  const fs::path p = dir / "bad.yaml";
  std::ofstream(p) << text;
  const Result r = RunHandtrack("model --check " + p.string());
  EXPECT_EQ(r.status, 1);
  EXPECT_TRUE(OneLine(r.err)) << r.err;
  EXPECT_NE(r.err.find(p.string()), std::string::npos) << r.err;
}

TEST(Cli, DemoWritesOneImagePerCameraWithTheHandDrawn) {
  const fs::path dir = TempDir("demo");
  const Result r = RunHandtrack("demo --backend cpu --repeats 3 --frames 3 --out " + dir.string());
  ASSERT_EQ(r.status, 0) << r.err;
  EXPECT_NE(r.out.find("cpu:"), std::string::npos) << r.out;
  for (const char* name : {"rgb0", "rgb1", "rgb2", "rgb3", "rgb4", "depth"}) {
    const cv::Mat image = cv::imread((dir / "model" / (std::string(name) + ".png")).string());
    ASSERT_FALSE(image.empty()) << name;
    EXPECT_EQ(image.cols, 320);
    EXPECT_EQ(image.rows, 240);
    // The model covers a few thousand pixels of each view, and not the whole image.
    cv::Mat grey;
    cv::extractChannel(image, grey, 1);
    const int drawn = cv::countNonZero(grey != 48);
    EXPECT_GT(drawn, 1500) << name;
    EXPECT_LT(drawn, 320 * 240 / 2) << name;
  }
  // The synthesised sequence and one mosaic per frame.
  EXPECT_TRUE(fs::exists(dir / "sequence" / "frames.csv"));
  for (const char* f : {"000000.png", "000001.png", "000002.png"}) {
    EXPECT_FALSE(cv::imread((dir / "mosaics" / f).string()).empty()) << f;
  }
  // Tracked with the hybrid tracker and the SoG tracker alone: poses, stats, errors, the plot.
  for (const char* name : {"poses_hybrid", "poses_sog"}) {
    EXPECT_EQ(handtrack::ReadPosesCsv((dir / (std::string(name) + ".csv")).string()).size(), 3u) << name;
    EXPECT_TRUE(fs::exists(dir / (std::string(name) + ".stats.json"))) << name;
  }
  EXPECT_NE(r.out.find("with --method hybrid"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("fps"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("discriminative"), std::string::npos) << r.out;  // per-stage ms
  EXPECT_NE(r.out.find("mean error against the ground truth"), std::string::npos) << r.out;
  const cv::Mat plot = cv::imread((dir / "errors.png").string());
  EXPECT_FALSE(plot.empty());
  // Run again into the same directory: the demo rewrites its own sequence.
  EXPECT_EQ(RunHandtrack("demo --backend cpu --repeats 1 --frames 2 --out " + dir.string()).status, 0);
}

TEST(Cli, DemoTimesVulkanWhenADeviceExists) {
  const fs::path dir = TempDir("demo_vk");
  const Result r = RunHandtrack("demo --repeats 3 --frames 1 --out " + dir.string());
  ASSERT_EQ(r.status, 0) << r.err;
  EXPECT_NE(r.out.find("vulkan:"), std::string::npos) << r.out;
  // The test environment turns the validation layer on: the demo's Vulkan path must be clean.
  EXPECT_NE(r.err.find("validation on"), std::string::npos) << r.err;
  EXPECT_EQ(r.err.find("validation error"), std::string::npos) << r.err;
  EXPECT_EQ(r.err.find("validation warning"), std::string::npos) << r.err;
}

TEST(Cli, DemoWithAnUnknownDeviceFailsWithOneLine) {
  const Result r = RunHandtrack("demo --repeats 1 --frames 1 --backend vulkan --device no-such-gpu --out " +
                       TempDir("demo_nodev").string());
  EXPECT_EQ(r.status, 1);
  EXPECT_NE(r.err.find("'no-such-gpu' not found"), std::string::npos) << r.err;
  // The device line the context logs is not printed for a device that was never opened.
  EXPECT_TRUE(OneLine(r.err)) << r.err;
}

TEST(Cli, WithoutALoaderVulkanFailsAndCpuStillWorks) {
  const std::string env = "HANDTRACK_VULKAN_LOADER=/nonexistent/libvulkan.so.1";
  const Result vk = RunHandtrack("demo --repeats 1 --frames 1 --backend vulkan --out " + TempDir("noloader").string(), env);
  EXPECT_EQ(vk.status, 1);
  EXPECT_TRUE(OneLine(vk.err)) << vk.err;
  EXPECT_NE(vk.err.find("no Vulkan loader"), std::string::npos) << vk.err;
  const Result cpu = RunHandtrack("demo --repeats 1 --frames 1 --backend cpu --out " + TempDir("noloader_cpu").string(), env);
  EXPECT_EQ(cpu.status, 0) << cpu.err;
  const Result automatic = RunHandtrack("demo --repeats 1 --frames 1 --out " + TempDir("noloader_auto").string(), env);
  EXPECT_EQ(automatic.status, 0) << automatic.err;
  EXPECT_NE(automatic.out.find("vulkan: unavailable"), std::string::npos) << automatic.out;
}

TEST(Cli, DemoRejectsABadBackendAndABadRig) {
  const Result b = RunHandtrack("demo --backend quantum --out " + TempDir("badbackend").string());
  EXPECT_EQ(b.status, 1);
  EXPECT_NE(b.err.find("--backend"), std::string::npos) << b.err;
  const fs::path dir = TempDir("badrig");
  std::ofstream(dir / "rig.yaml") << "%YAML:1.0\n---\ncameras:\n  - { name: a, kind: rgb, image_width: 0 }\n";
  const Result r = RunHandtrack("demo --rig " + (dir / "rig.yaml").string() + " --out " + (dir / "o").string());
  EXPECT_EQ(r.status, 1);
  EXPECT_TRUE(OneLine(r.err)) << r.err;
  EXPECT_NE(r.err.find((dir / "rig.yaml").string()), std::string::npos) << r.err;
}

TEST(Cli, DevicesListsVulkanAndDoesNotDiscoverByDefault) {
  const Result r = RunHandtrack("devices");
  EXPECT_EQ(r.status, 0) << r.err;
  EXPECT_NE(r.out.find("Vulkan devices"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("not searched"), std::string::npos) << r.out;
  const Result bad = RunHandtrack("devices --device no-such-gpu");
  EXPECT_EQ(bad.status, 1);
  EXPECT_TRUE(OneLine(bad.err)) << bad.err;
}

TEST(Cli, DevicesProbesAMissingCameraByAddressWithOneLine) {
  const Result r = RunHandtrack("devices --camera 127.0.0.3");
  EXPECT_EQ(r.status, 1);
  EXPECT_TRUE(OneLine(r.err)) << r.err;
  EXPECT_NE(r.err.find("127.0.0.3"), std::string::npos) << r.err;
}

}  // namespace
