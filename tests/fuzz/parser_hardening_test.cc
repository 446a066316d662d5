// What the fuzzers found, one test per fix (docs/fuzzing.md lists the findings): each input is
// refused with a one-line handtrack::Error naming the file and saying what is wrong, where before
// it hung, crashed, allocated gigabytes, let another exception type escape or printed several
// lines.
#include <gtest/gtest.h>

#include <cstdint>
#include <fstream>
#include <functional>
#include <iterator>
#include <string>

#include "discriminative/discriminative_config.h"
#include "discriminative/fingertip_detector.h"
#include "fuzz/targets.h"
#include "generative/tracker_config.h"
#include "handtrack/error.h"
#include "io/pos3d.h"
#include "io/poses_csv.h"
#include "rig/rig.h"

namespace handtrack {
namespace {

// The message of the Error `parse` throws; fails the test when it throws none or another type.
std::string ErrorOf(const std::function<void()>& parse) {
  try {
    parse();
  } catch (const Error& e) {
    const std::string message = e.what();
    EXPECT_EQ(message.find_first_of("\r\n"), std::string::npos) << "not one line: " << message;
    return message;
  }
  ADD_FAILURE() << "no handtrack::Error";
  return "";
}

bool Contains(const std::string& text, const std::string& part) { return text.find(part) != std::string::npos; }

std::string Camera(const std::string& name, const std::string& translation = "[0., 0., 0.]") {
  return "  - name: " + name +
         "\n    kind: rgb\n    image_width: 320\n    image_height: 240\n"
         "    camera_matrix: [300., 0., 159.5, 0., 300., 119.5, 0., 0., 1.]\n"
         "    distortion_coefficients: [0., 0., 0., 0., 0.]\n"
         "    rotation: [1., 0., 0., 0., 1., 0., 0., 0., 1.]\n"
         "    translation: " + translation + "\n";
}

TEST(ParserHardening, ExcerptEscapesControlCharactersAndShortens) {
  EXPECT_EQ(Excerpt("a\r\nb\tc"), "a\\x0d\\x0ab\\x09c");
  EXPECT_EQ(Excerpt(std::string("x\0y", 3)), "x\\x00y");
  EXPECT_EQ(Excerpt("abcdef", 3), "abc...");
  EXPECT_EQ(Excerpt("abc", 3), "abc");
}

// OpenCV 4.6's parser never returned on these: a '...' line, or a first map indented on its
// first line and a '---', then a document starting with '-'.
TEST(ParserHardening, SecondYamlDocumentIsRefusedInsteadOfHanging) {
  const std::string rig = "cameras:\n" + Camera("rgb0");
  std::string e = ErrorOf([&] { ParseRig(rig + "...\n-x\n", "r.yaml"); });
  EXPECT_TRUE(Contains(e, "r.yaml: line 10: a second YAML document ('...')")) << e;
  e = ErrorOf([&] { ParseTrackerConfig(" optimiser: {grow: 1.5}\n---\n-2\n", "t.yaml"); });
  EXPECT_TRUE(Contains(e, "t.yaml: line 1: expected a field name at the start of the line")) << e;
  e = ErrorOf([&] { ParseTrackerConfig("  %YAML:1.0\n---\n-2\n", "t.yaml"); });
  EXPECT_TRUE(Contains(e, "t.yaml: line 1: expected a field name")) << e;
  // The layouts the project's files have still parse: header, comments, one '---'.
  EXPECT_EQ(ParseRig("%YAML:1.0\n# a rig\n---  # cameras\n" + rig, "r.yaml").cameras.size(), 1u);
}

// OpenCV stops at a NUL: the fields after it were silently dropped.
TEST(ParserHardening, NulByteIsRefused) {
  const std::string text("optimiser:\n  grow: 1.5\n\0  shrink: 2\n", 36);
  const std::string e = ErrorOf([&] { ParseTrackerConfig(text, "t.yaml"); });
  EXPECT_EQ(e, "t.yaml: contains a NUL byte (not a text file)");
}

// OpenCV's parser throws std::length_error on a key that starts with ':'.
TEST(ParserHardening, ParserExceptionsOfOtherTypesBecomeErrors) {
  const std::string text = "optimiser:\n  max_iterations: 5\n  ::SearchFinger\n";
  const std::string e = ErrorOf([&] { ParseTrackerConfig(text, "t.yaml"); });
  EXPECT_TRUE(Contains(e, "t.yaml: not valid YAML (the parser failed: ")) << e;
}

// cv::FileNode::operator[] on a section that is not a map threw cv::Exception.
TEST(ParserHardening, SectionThatIsNotAMapIsRefused) {
  std::string e = ErrorOf([] { ParseDiscriminativeConfig("segmentation: 5\n", "d.yaml"); });
  EXPECT_EQ(e, "d.yaml: segmentation must be a map");
  e = ErrorOf([] { ParseDiscriminativeConfig("retrieval: [1, 2]\n", "d.yaml"); });
  EXPECT_EQ(e, "d.yaml: retrieval must be a map");
  // OpenCV reads a section left empty as an empty string, not as a map (as config/tracker.yaml's
  // reader already said).
  e = ErrorOf([] { ParseDiscriminativeConfig("segmentation:\n", "d.yaml"); });
  EXPECT_EQ(e, "d.yaml: segmentation must be a map");
  EXPECT_EQ(ParseDiscriminativeConfig("segmentation: {depth_band_mm: 120.}\n", "d.yaml").segmentation.depth_band_mm,
            120.);
}

// OpenCV allocates rows x cols of an !!opencv-matrix before reading its data, and reads a rows or
// cols that is not a number as INT_MAX: 16 GB for a 3x1 vector.
TEST(ParserHardening, MatrixShapeIsCheckedBeforeOpenCvAllocatesIt) {
  auto rig_with_translation = [](const std::string& translation) {
    return "cameras:\n" + Camera("rgb0", translation);
  };
  std::string e = ErrorOf([&] {
    ParseRig(rig_with_translation("!!opencv-matrix\n      rows: 3\n      cols: 2147483647\n      dt: d\n"
                                  "      data: [ 1., 2., 3. ]"),
             "r.yaml");
  });
  EXPECT_TRUE(Contains(e, "r.yaml: cameras[0] 'rgb0': field 'translation' must be 3x1, got 3x2147483647")) << e;
  e = ErrorOf([&] {
    ParseRig(rig_with_translation("!!opencv-matrix\n      rows: 3\n      cols: x\n      dt: d\n"
                                  "      data: [ 1., 2., 3. ]"),
             "r.yaml");
  });
  EXPECT_TRUE(Contains(e, "field 'translation' is not a valid matrix (rows and cols must be positive integers)"))
      << e;
  // A two-channel 3x1 matrix is six numbers, not a 3-vector.
  e = ErrorOf([&] {
    ParseRig(rig_with_translation("!!opencv-matrix\n      rows: 3\n      cols: 1\n      dt: \"2d\"\n"
                                  "      data: [ 1., 2., 3., 4., 5., 6. ]"),
             "r.yaml");
  });
  EXPECT_TRUE(Contains(e, "field 'translation' is not a valid matrix")) << e;
  // The usual form still reads.
  const Rig rig = ParseRig(rig_with_translation("!!opencv-matrix\n      rows: 3\n      cols: 1\n      dt: d\n"
                                                "      data: [ 1., 2., 3. ]"),
                           "r.yaml");
  EXPECT_EQ(rig.cameras[0].t, Eigen::Vector3d(1, 2, 3));
}

TEST(ParserHardening, DistortionRowsTimesColsDoesNotOverflow) {
  std::string text = "cameras:\n" + Camera("rgb0");
  text.replace(text.find("[0., 0., 0., 0., 0.]"), 20,
               "!!opencv-matrix\n      rows: 65536\n      cols: 65536\n      dt: d\n      data: [ 0. ]");
  const std::string e = ErrorOf([&] { ParseRig(text, "r.yaml"); });
  EXPECT_TRUE(Contains(e, "must have 5 (k1 k2 p1 p2 k3) or 4 coefficients, got 4294967296")) << e;
}

// A quoted "\n" in a name went into every message that names the camera.
TEST(ParserHardening, StringWithAControlCharacterIsRefused) {
  const std::string e = ErrorOf([] { ParseRig("cameras:\n" + Camera("\"a\\nb\""), "r.yaml"); });
  EXPECT_EQ(e, "r.yaml: cameras[0]: field 'name' must be one line of printable text, got 'a\\x0ab'");
}

TEST(ParserHardening, RankerTreeCountTimesTenDoesNotOverflow) {
  std::ifstream in(std::string(HANDTRACK_SOURCE_DIR) + "/fuzz/corpus/detector_model/v6.yaml");
  std::string text((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  ASSERT_NE(text.find("ranker_trees: 1\n"), std::string::npos);
  text.replace(text.find("ranker_trees: 1\n"), 16, "ranker_trees: 1000000000\n");
  const std::string e = ErrorOf([&] { ParseDetectorModel(text, "m.yaml"); });
  EXPECT_TRUE(Contains(e, "m.yaml: ranker_nodes has 10 numbers, 1000000000 trees need 10000000000")) << e;
}

// CSV cells and Pos3D lines are quoted in messages: a '\r' inside one split the message.
TEST(ParserHardening, QuotedCellsAndLinesStayOneLine) {
  std::string e = ErrorOf([] { ParsePos3D("1, 2, 3\n4, 5\r6, x\n", "p.txt"); });
  EXPECT_EQ(e, "p.txt:2: expected three numbers \"x, y, z\", got \"4, 5\\x0d6, x\"");
  e = ErrorOf([] { ParsePosesCsv("fr\rame,tx\n", "poses.csv"); });
  EXPECT_EQ(e, "poses.csv:1: header column 1 is 'fr\\x0dame', expected 'frame'");
}

// The sites come back indexed by frame: frame 99999999 asked for 15 GB, INT_MAX overflowed.
TEST(ParserHardening, PoseSitesRefuseAFrameIndexBeyondTheBound) {
  std::ifstream in(std::string(HANDTRACK_SOURCE_DIR) + "/fuzz/corpus/poses_csv/poses.csv");
  std::string text((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  const size_t row = text.find("\n2,");
  ASSERT_NE(row, std::string::npos);
  for (const std::string frame : {"1000000", "2147483647"}) {
    std::string bad = text;
    bad.replace(row + 1, 1, frame);
    const std::string e = ErrorOf([&] { ParsePoseSites(bad, "poses.csv"); });
    EXPECT_EQ(e, "poses.csv: frame " + frame + " is beyond the last frame 999999 a poses file may have (the "
                 "sites are returned by frame index)");
    EXPECT_EQ(ParsePosesCsv(bad, "poses.csv").back().frame, std::stoi(frame));  // the file itself is fine
  }
}

// The CRC-32 of PNG chunks (ISO 3309), bit by bit.
uint32_t Crc32(const std::string& bytes) {
  uint32_t crc = 0xffffffffu;
  for (const char ch : bytes) {
    crc ^= static_cast<unsigned char>(ch);
    for (int k = 0; k < 8; ++k) crc = crc & 1 ? (crc >> 1) ^ 0xedb88320u : crc >> 1;
  }
  return crc ^ 0xffffffffu;
}

void AppendBigEndian(uint32_t v, std::string* out) {
  for (int s = 24; s >= 0; s -= 8) *out += static_cast<char>(v >> s & 0xff);
}

std::string PngChunk(const std::string& type, const std::string& data) {
  std::string out;
  AppendBigEndian(static_cast<uint32_t>(data.size()), &out);
  out += type + data;
  AppendBigEndian(Crc32(type + data), &out);
  return out;
}

// A PNG of 69 bytes whose header claims 30000x30000 pixels: cv::imread allocated 2.7 GB for it.
TEST(ParserHardening, PngHeaderSizeIsCheckedBeforeDecoding) {
  std::string ihdr;
  AppendBigEndian(30000, &ihdr);
  AppendBigEndian(30000, &ihdr);
  ihdr += std::string("\x08\x02\x00\x00\x00", 5);  // 8-bit RGB
  const std::string png = std::string("\x89PNG\r\n\x1a\n", 8) + PngChunk("IHDR", ihdr) + PngChunk("IDAT", "") +
                          PngChunk("IEND", "");
  const fuzz::Target* image = fuzz::FindTarget("image");
  ASSERT_NE(image, nullptr);
  const fuzz::Outcome outcome = fuzz::CheckInput(*image, png);
  EXPECT_EQ(outcome.problem, "");
  EXPECT_EQ(outcome.accepted, 0);
  ASSERT_EQ(outcome.refusals.size(), 3u);  // the RGB frame, the depth frame and the background
  for (const std::string& e : outcome.refusals) {
    EXPECT_TRUE(Contains(e, ".png: image is 30000x30000, rig.yaml says camera 'c' is 8x6")) << e;
  }
  // Not a PNG at all, though it ends like one.
  const fuzz::Outcome other = fuzz::CheckInput(*image, "GIF89a" + PngChunk("IEND", ""));
  ASSERT_EQ(other.refusals.size(), 3u);
  for (const std::string& e : other.refusals) {
    EXPECT_TRUE(Contains(e, ".png: cannot decode PNG (not a PNG file: no PNG signature and header)")) << e;
  }
}

}  // namespace
}  // namespace handtrack
