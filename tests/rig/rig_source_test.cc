// The optional `source:` block of a rig camera (rig/camera_source.h): what it reads, that it
// survives SaveRig/LoadRig, that files without it still load, and one test per bad field, each
// message one line naming the file, the camera and the field.
#include <gtest/gtest.h>

#include <filesystem>
#include <initializer_list>
#include <string>
#include <unistd.h>

#include "handtrack/error.h"
#include "rig/rig.h"
#include "scratch_dir.h"

namespace handtrack {
namespace {

// One rgb camera whose `source` is `source_yaml` (indented lines, or empty for none).
std::string RigWithSource(const std::string& source_yaml) {
  return "cameras:\n"
         "  -\n"
         "    name: rgb0\n"
         "    kind: rgb\n"
         "    image_width: 320\n"
         "    image_height: 240\n"
         "    camera_matrix: [300, 0, 159.5, 0, 300, 119.5, 0, 0, 1]\n"
         "    distortion_coefficients: [0, 0, 0, 0, 0]\n"
         "    rotation: [1, 0, 0, 0, 1, 0, 0, 0, 1]\n"
         "    translation: [0, 0, 0]\n" +
         source_yaml;
}

void ExpectSourceError(const std::string& source_yaml, std::initializer_list<const char*> needles) {
  try {
    ParseRig(RigWithSource(source_yaml), "bad.yaml");
    ADD_FAILURE() << "accepted:\n" << source_yaml;
  } catch (const Error& e) {
    const std::string message = e.what();
    EXPECT_EQ(message.find('\n'), std::string::npos) << message;
    EXPECT_EQ(message.rfind("bad.yaml: cameras[0] 'rgb0'", 0), 0u) << message;
    for (const char* needle : needles) {
      EXPECT_NE(message.find(needle), std::string::npos) << "'" << needle << "' in: " << message;
    }
  }
}

TEST(RigSourceTest, CameraWithoutSourceHasDefaults) {
  const Rig rig = ParseRig(RigWithSource(""), "ok.yaml");
  EXPECT_TRUE(rig.cameras[0].source.empty());
  EXPECT_EQ(rig.cameras[0].source_options, CameraSource());
  EXPECT_EQ(CameraSource().packet_resend, PacketResend::kAuto);
  EXPECT_EQ(CameraSource().socket_buffer_bytes, 4 * 1024 * 1024);
}

TEST(RigSourceTest, ReadsEveryField) {
  const Rig rig = ParseRig(RigWithSource("    source:\n"
                                         "      address: \"127.0.0.7\"\n"
                                         "      pixel_format: BGR8\n"
                                         "      region: [16, 8, 320, 240]\n"
                                         "      frame_rate: 60\n"
                                         "      trigger: \"line:Line2\"\n"
                                         "      packet_size: 8000\n"
                                         "      socket_buffer: 1048576\n"
                                         "      packet_resend: always\n"
                                         "      depth_scale_feature: Scan3dCoordinateScale\n"
                                         "      frame_timeout_s: 0.5\n"),
                           "ok.yaml");
  const Camera& c = rig.cameras[0];
  const CameraSource& s = c.source_options;
  EXPECT_EQ(c.source, "127.0.0.7");
  EXPECT_EQ(s.lookup, SourceLookup::kAddress);
  EXPECT_EQ(s.pixel_format, "BGR8");
  EXPECT_EQ(s.offset_x, 16);
  EXPECT_EQ(s.offset_y, 8);
  EXPECT_DOUBLE_EQ(s.frame_rate, 60.0);
  EXPECT_EQ(s.trigger, TriggerMode::kLine);
  EXPECT_EQ(s.trigger_line, "Line2");
  EXPECT_EQ(s.packet_size, 8000);
  EXPECT_EQ(s.socket_buffer_bytes, 1048576);
  EXPECT_EQ(s.packet_resend, PacketResend::kAlways);
  EXPECT_EQ(s.depth_scale_feature, "Scan3dCoordinateScale");
  EXPECT_DOUBLE_EQ(s.frame_timeout_s, 0.5);
}

TEST(RigSourceTest, SerialAndDeviceIdLookupsAndSoftwareTrigger) {
  const Rig a = ParseRig(RigWithSource("    source: { serial: \"21234567\", trigger: software, socket_buffer: auto }\n"), "ok.yaml");
  EXPECT_EQ(a.cameras[0].source, "21234567");
  EXPECT_EQ(a.cameras[0].source_options.lookup, SourceLookup::kSerial);
  EXPECT_EQ(a.cameras[0].source_options.trigger, TriggerMode::kSoftware);
  EXPECT_EQ(a.cameras[0].source_options.socket_buffer_bytes, 0);
  const Rig b = ParseRig(RigWithSource("    source: { device_id: Basler-21234567 }\n"), "ok.yaml");
  EXPECT_EQ(b.cameras[0].source, "Basler-21234567");
  EXPECT_EQ(b.cameras[0].source_options.lookup, SourceLookup::kDeviceId);
}

TEST(RigSourceTest, SaveLoadRoundTripKeepsTheSourceBlock) {
  const std::filesystem::path path = testing::ScratchPath("rig_source.yaml");
  Rig rig = DefaultRig();
  for (size_t i = 0; i < rig.cameras.size(); ++i) {
    Camera& c = rig.cameras[i];
    c.source = "127.0.0." + std::to_string(i + 2);
    c.source_options.lookup = SourceLookup::kAddress;
    c.source_options.pixel_format = c.kind == CameraKind::kDepth ? "Mono16" : "RGB8";
    c.source_options.offset_x = static_cast<int>(i);
    c.source_options.frame_rate = 12.5;
    c.source_options.packet_size = 9000;
    c.source_options.trigger = i == 1 ? TriggerMode::kLine : TriggerMode::kSoftware;
    c.source_options.trigger_line = i == 1 ? "Line3" : "Line1";
    c.source_options.packet_resend = i % 3 == 0 ? PacketResend::kNever : i % 3 == 1 ? PacketResend::kAlways : PacketResend::kAuto;
    c.source_options.socket_buffer_bytes = i == 2 ? 0 : 2000000;
    c.source_options.frame_timeout_s = 0.25;
  }
  rig.cameras.back().source_options.depth_scale_feature = "Scan3dCoordinateScale";
  SaveRig(rig, path.string());
  const Rig loaded = LoadRig(path.string());
  std::filesystem::remove(path);
  ASSERT_EQ(loaded.cameras.size(), rig.cameras.size());
  for (size_t i = 0; i < rig.cameras.size(); ++i) {
    EXPECT_EQ(loaded.cameras[i].source, rig.cameras[i].source);
    EXPECT_EQ(loaded.cameras[i].source_options, rig.cameras[i].source_options) << rig.cameras[i].name;
  }
}

TEST(RigSourceTest, RejectsNoOrTwoLookups) {
  ExpectSourceError("    source: { pixel_format: RGB8 }\n", {"source", "exactly one", "got 0"});
  ExpectSourceError("    source: { address: \"127.0.0.2\", serial: X1 }\n", {"source", "exactly one", "got 2"});
}

TEST(RigSourceTest, RejectsAnUnknownKeyWithTheNearestKnownOne) {
  ExpectSourceError("    source: { address: \"127.0.0.2\", frame_rat: 30 }\n",
                    {"source: unknown key 'frame_rat'", "did you mean 'frame_rate'"});
  ExpectSourceError("    source: { address: \"127.0.0.2\", packet_resent: always }\n",
                    {"unknown key 'packet_resent'", "did you mean 'packet_resend'"});
}

TEST(RigSourceTest, RejectsARegionOfAnotherSize) {
  ExpectSourceError("    source: { address: \"127.0.0.2\", region: [0, 0, 640, 480] }\n",
                    {"region", "640x480", "320x240"});
  ExpectSourceError("    source: { address: \"127.0.0.2\", region: [-1, 0, 320, 240] }\n", {"region", "non-negative"});
  ExpectSourceError("    source: { address: \"127.0.0.2\", region: [0, 0, 320] }\n", {"region"});
}

TEST(RigSourceTest, RejectsBadTriggerResendPacketSizeAndTimeout) {
  ExpectSourceError("    source: { address: \"127.0.0.2\", trigger: sometimes }\n", {"trigger", "sometimes"});
  ExpectSourceError("    source: { address: \"127.0.0.2\", packet_resend: maybe }\n", {"packet_resend", "maybe"});
  ExpectSourceError("    source: { address: \"127.0.0.2\", packet_size: 100 }\n", {"packet_size", "576"});
  ExpectSourceError("    source: { address: \"127.0.0.2\", socket_buffer: big }\n", {"socket_buffer", "auto"});
  ExpectSourceError("    source: { address: \"127.0.0.2\", frame_timeout_s: 0 }\n", {"frame_timeout_s", "positive"});
  ExpectSourceError("    source: { address: \"127.0.0.2\", frame_rate: -5 }\n", {"frame_rate"});
  ExpectSourceError("    source: [1, 2]\n", {"source", "string or a map"});
}

}  // namespace
}  // namespace handtrack
