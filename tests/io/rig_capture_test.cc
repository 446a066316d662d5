// Live capture over real GigE Vision packets on loopback: a FakeRig (in-process
// ArvGvFakeCamera per camera, 127.0.0.x only, opened by address: nothing is broadcast) read by
// RigCapture. Each test uses its own addresses, so a fake's port is never reused at once.
#include <gtest/gtest.h>

#include <dirent.h>
#include <sys/socket.h>
#include <sys/stat.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cstdlib>
#include <thread>

#include "capture_test_util.h"
#include "handtrack/error.h"
#include "io/aravis_camera.h"
#include "io/fake_rig.h"
#include "io/rig_capture.h"

namespace handtrack {
namespace {

using testing::DistinctFrames;
using testing::FrameOf;

constexpr int kFrames = 6;

FakeRigOptions Fakes(int first_host, double fps, double loss_permille = 0.0) {
  FakeRigOptions o;
  o.first_host = first_host;
  o.fps = fps;
  o.loss_permille = loss_permille;
  return o;
}

RigCaptureOptions Capture(SyncOptions::Delivery delivery) {
  RigCaptureOptions o;
  o.sync.delivery = delivery;
  o.sync.queue_capacity = 64;
  o.sync.clock = SyncOptions::Clock::kDevice;  // the fakes of one FakeRig share one clock
  return o;
}

// Every image of a set is the source image of one frame, the same frame for every camera.
int CheckSetIsOneFrame(const std::vector<std::vector<cv::Mat>>& frames, const Rig& rig, const LiveFrameSet& set) {
  const std::vector<int> rgb = rig.RgbCameraIndices();
  int frame = -2;
  for (size_t k = 0; k < rgb.size(); ++k) {
    if (!set.frame.rgb_present[k]) continue;
    const int f = FrameOf(frames, rgb[k], set.frame.rgb[k]);
    EXPECT_GE(f, 0) << rig.cameras[rgb[k]].name << ": an image that is no source frame";
    if (frame == -2) frame = f;
    EXPECT_EQ(f, frame) << rig.cameras[rgb[k]].name << " is out of step";
  }
  if (set.frame.depth_present) {
    EXPECT_EQ(FrameOf(frames, rig.DepthCameraIndex(), set.frame.depth), frame) << "depth is out of step";
  }
  return frame;
}

// Whether every image of the set is one of the source frames (any frame, any camera order).
bool AllSourceImages(const std::vector<std::vector<cv::Mat>>& frames, const Rig& rig, const LiveFrameSet& set) {
  const std::vector<int> rgb = rig.RgbCameraIndices();
  for (size_t k = 0; k < rgb.size(); ++k) {
    if (set.frame.rgb_present[k] && FrameOf(frames, rgb[k], set.frame.rgb[k]) < 0) return false;
  }
  return !set.frame.depth_present || FrameOf(frames, rig.DepthCameraIndex(), set.frame.depth) >= 0;
}

// The largest receive buffer of this process's UDP sockets, bytes as the kernel reports them.
int LargestUdpReceiveBuffer() {
  int largest = 0;
  DIR* dir = opendir("/proc/self/fd");
  if (dir == nullptr) return -1;
  while (const dirent* entry = readdir(dir)) {
    const int fd = std::atoi(entry->d_name);
    struct stat st;
    int type = 0, size = 0;
    socklen_t length = sizeof type;
    if (fd <= 2 || fstat(fd, &st) != 0 || !S_ISSOCK(st.st_mode)) continue;
    if (getsockopt(fd, SOL_SOCKET, SO_TYPE, &type, &length) != 0 || type != SOCK_DGRAM) continue;
    length = sizeof size;
    if (getsockopt(fd, SOL_SOCKET, SO_RCVBUF, &size, &length) == 0) largest = std::max(largest, size);
  }
  closedir(dir);
  return largest;
}

// The stream socket has the rig's receive buffer before the first image, not from the first
// image on (Aravis's own sizing): a first image bigger than the kernel's default buffer would
// otherwise be lost whenever the stream thread is late for it. The camera waits for a software
// trigger, so no image has arrived when the buffer is measured.
TEST(RigCaptureTest, TheStreamSocketIsSizedBeforeTheFirstImage) {
  const Rig rig = DefaultRig();
  FakeRig fakes(rig, DistinctFrames(rig, 1), Fakes(60, 10.0));
  Camera camera = fakes.rig().cameras[0];
  camera.source_options.trigger = TriggerMode::kSoftware;
  std::atomic<int> images{0};
  AravisCamera client(camera, 0, [&](CapturedFrame) { ++images; });
  client.Open();
  const int before = LargestUdpReceiveBuffer();
  client.Start();
  const int after = LargestUdpReceiveBuffer();
  EXPECT_EQ(images.load(), 0) << "an image arrived before the buffer was measured";
  EXPECT_LT(before, camera.source_options.socket_buffer_bytes);
  EXPECT_GE(after, camera.source_options.socket_buffer_bytes) << "before: " << before;
  client.Close();
}

TEST(RigCaptureTest, EverySetIsOneSourceFrameByteForByteAndInOrder) {
  const Rig rig = DefaultRig();
  const auto frames = DistinctFrames(rig, kFrames);
  FakeRig fakes(rig, frames, Fakes(10, 20.0));
  RigCapture capture(fakes.rig(), Capture(SyncOptions::Delivery::kEvery));
  capture.Start();
  // The in-process fakes can send their own test pattern for the first image or two, while the
  // client is still configuring them (seen on a 2-core machine in CI): those sets are skipped,
  // at most two, and never after the first set of source images.
  LiveFrameSet set;
  int skipped = 0;
  for (;;) {
    ASSERT_TRUE(capture.Next(&set, 2.0)) << "no first set";
    if (AllSourceImages(frames, fakes.rig(), set)) break;
    ASSERT_LT(++skipped, 3) << "the fakes kept sending images that are no source frame";
  }
  std::vector<int> order = {CheckSetIsOneFrame(frames, fakes.rig(), set)};
  for (int i = 1; i < 2 * kFrames; ++i) {
    ASSERT_TRUE(capture.Next(&set, 2.0)) << "set " << i;
    order.push_back(CheckSetIsOneFrame(frames, fakes.rig(), set));
  }
  const CaptureStats s = capture.stats();
  capture.Stop();
  uint64_t lost = s.sets_overflow + s.sets_incomplete;
  for (const CameraCounters& c : s.cameras) lost += c.failed + c.dropped + c.late;
  // Every set is whole; it is the next frame unless an image was lost, and then the loss was
  // counted. The fakes hold frame 0 until every camera streams, and their start is not
  // synchronised with the client's first set: the first set can be frame 0 more than once
  // (at most three times) or already frame 1. From the first change on, the frames follow
  // one another.
  int held = 1;
  while (held < 3 && order[held] == order[0]) ++held;
  ASSERT_NE(order[held], order[0]) << "the first frame is held for more than three sets";
  if (lost == 0) {
    for (int i = held; i < 2 * kFrames; ++i) {
      EXPECT_EQ(order[i], (order[0] + 1 + i - held) % kFrames) << FormatCaptureStats(s);
    }
  } else {
    std::cout << "losses under load, order not checked:\n" << FormatCaptureStats(s);
    for (int i = held + 1; i < 2 * kFrames; ++i) EXPECT_NE(order[i], order[i - 1]) << "a frame delivered twice";
  }
}

TEST(RigCaptureTest, ACameraAbsentAtStartIsAnErrorNamingIt) {
  Rig rig = DefaultRig();
  const auto frames = DistinctFrames(rig, 2);
  FakeRig fakes(rig, frames, Fakes(20, 10.0));
  Rig wanted = fakes.rig();
  wanted.cameras[3].source = "127.0.0.99";  // nothing listens there
  RigCapture capture(wanted, Capture(SyncOptions::Delivery::kNewest));
  try {
    capture.Start();
    ADD_FAILURE() << "started without camera 3";
  } catch (const Error& e) {
    const std::string m = e.what();
    EXPECT_NE(m.find("'" + wanted.cameras[3].name + "'"), std::string::npos) << m;
    EXPECT_NE(m.find("127.0.0.99"), std::string::npos) << m;
    EXPECT_EQ(m.find('\n'), std::string::npos) << m;
  }
}

TEST(RigCaptureTest, AWrongPixelFormatIsAnErrorNamingTheCamera) {
  const Rig rig = DefaultRig();
  const auto frames = DistinctFrames(rig, 2);
  FakeRig fakes(rig, frames, Fakes(30, 10.0));
  {
    // The fake has no Coord3D_C16: the camera refuses it.
    Rig wanted = fakes.rig();
    wanted.cameras[wanted.DepthCameraIndex()].source_options.pixel_format = "Coord3D_C16";
    RigCapture capture(wanted, Capture(SyncOptions::Delivery::kNewest));
    try {
      capture.Start();
      ADD_FAILURE() << "accepted Coord3D_C16 from a camera without it";
    } catch (const Error& e) {
      const std::string m = e.what();
      EXPECT_NE(m.find("'depth'"), std::string::npos) << m;
      EXPECT_NE(m.find("Coord3D_C16"), std::string::npos) << m;
    }
  }
  {
    // A format handtrack cannot use for that kind of camera: refused before streaming.
    Rig wanted = fakes.rig();
    wanted.cameras[0].source_options.pixel_format = "Mono16";
    RigCapture capture(wanted, Capture(SyncOptions::Delivery::kNewest));
    try {
      capture.Start();
      ADD_FAILURE() << "accepted Mono16 for an rgb camera";
    } catch (const Error& e) {
      const std::string m = e.what();
      EXPECT_NE(m.find("'" + wanted.cameras[0].name + "'"), std::string::npos) << m;
      EXPECT_NE(m.find("Mono16"), std::string::npos) << m;
    }
  }
}

TEST(RigCaptureTest, AWithdrawnControlChannelIsReportedByNameWithinTwoSecondsAndCaptureGoesOn) {
  const Rig rig = DefaultRig();
  const auto frames = DistinctFrames(rig, kFrames);
  FakeRig fakes(rig, frames, Fakes(40, 20.0));
  RigCaptureOptions options = Capture(SyncOptions::Delivery::kNewest);
  options.reconnect_interval_s = 0.5;
  RigCapture capture(fakes.rig(), options);
  capture.Start();
  LiveFrameSet set;
  for (int i = 0; i < 3; ++i) ASSERT_TRUE(capture.Next(&set, 2.0));
  const int victim = 2;
  const std::string name = "'" + fakes.rig().cameras[victim].name + "'";
  const auto withdrawn = std::chrono::steady_clock::now();
  fakes.WithdrawControl(victim);
  std::string lost;
  double seconds = 0;
  while (lost.empty() && seconds < 5.0) {
    for (const std::string& e : capture.TakeEvents()) {
      if (e.find(name) != std::string::npos && e.find("lost") != std::string::npos) lost = e;
    }
    capture.Next(&set, 0.05);
    seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - withdrawn).count();
  }
  ASSERT_FALSE(lost.empty()) << "no report naming " << name;
  EXPECT_LE(seconds, 2.0) << lost;
  // The others go on: complete sets without the lost camera, each still one source frame.
  int without = 0;
  for (int i = 0; i < 20 && without < 3; ++i) {
    if (!capture.Next(&set, 1.0)) continue;
    CheckSetIsOneFrame(frames, fakes.rig(), set);
    if (!set.present[victim]) ++without;
  }
  EXPECT_GE(without, 1) << "no set came while the camera was lost";
  // And the camera comes back: the fake hands control to a new client.
  bool reconnected = false;
  for (int i = 0; i < 100 && !reconnected; ++i) {
    for (const std::string& e : capture.TakeEvents()) reconnected |= e.find(name + " (") != std::string::npos && e.find("reconnected") != std::string::npos;
    capture.Next(&set, 0.05);
  }
  EXPECT_TRUE(reconnected);
  const CaptureStats s = capture.stats();
  capture.Stop();
  EXPECT_EQ(s.cameras[victim].lost, 1u);
}

TEST(RigCaptureTest, OnePercentPacketLossIsCountedAndNoBrokenImageIsPassedOn) {
  const Rig rig = DefaultRig();
  const auto frames = DistinctFrames(rig, kFrames);
  FakeRig fakes(rig, frames, Fakes(50, 25.0, 10.0));
  RigCapture capture(fakes.rig(), Capture(SyncOptions::Delivery::kEvery));
  capture.Start();
  int sets = 0;
  const auto start = std::chrono::steady_clock::now();
  while (std::chrono::steady_clock::now() - start < std::chrono::seconds(3)) {
    LiveFrameSet set;
    if (!capture.Next(&set, 0.5)) continue;
    EXPECT_GE(CheckSetIsOneFrame(frames, fakes.rig(), set), 0);
    ++sets;
  }
  const CaptureStats s = capture.stats();
  capture.Stop();
  uint64_t failed = 0, frames_ok = 0;
  for (const CameraCounters& c : s.cameras) failed += c.failed, frames_ok += c.frames;
  EXPECT_GT(failed, 0u) << FormatCaptureStats(s);
  EXPECT_GT(frames_ok, 0u);
  EXPECT_GT(sets, 0) << FormatCaptureStats(s);
  std::cout << "1% loss, 3 s at 25 fps: " << sets << " sets\n" << FormatCaptureStats(s);
}

// 1 % packet loss on six cameras: a complete set needs all six images, which few slots have. With
// partial sets, nearly every depth image that arrived whole becomes a set, with the RGB images of
// its slot that did (each one the source frame of that slot, never a broken image).
TEST(RigCaptureTest, UnderOnePercentPacketLossPartialSetsKeepNearlyEveryDepthFrame) {
  const Rig rig = DefaultRig();
  const auto frames = DistinctFrames(rig, kFrames);
  FakeRig fakes(rig, frames, Fakes(180, 25.0, 10.0));
  RigCaptureOptions options = Capture(SyncOptions::Delivery::kEvery);
  options.sync.partial_sets = true;
  RigCapture capture(fakes.rig(), options);
  capture.Start();
  int sets = 0, partial = 0;
  const auto start = std::chrono::steady_clock::now();
  while (std::chrono::steady_clock::now() - start < std::chrono::seconds(4)) {
    LiveFrameSet set;
    if (!capture.Next(&set, 0.5)) continue;
    EXPECT_TRUE(set.frame.depth_present);
    EXPECT_GE(CheckSetIsOneFrame(frames, fakes.rig(), set), 0);
    ++sets;
    partial += set.partial ? 1 : 0;
  }
  const CaptureStats s = capture.stats();
  capture.Stop();
  const CameraCounters& depth = s.cameras[fakes.rig().DepthCameraIndex()];
  // Depth images after the first set, less the last slot or two still waiting at the end.
  const int depth_images = static_cast<int>(depth.frames - depth.warmup) - 2;
  std::cout << "1% loss, 4 s at 25 fps: " << sets << " sets (" << partial << " partial) of " << depth_images
            << " depth images\n" << FormatCaptureStats(s);
  EXPECT_GT(partial, 0) << FormatCaptureStats(s);
  EXPECT_EQ(static_cast<uint64_t>(partial), s.sets_partial);
  EXPECT_GE(sets, 0.95 * depth_images) << FormatCaptureStats(s);
  EXPECT_EQ(depth.dropped, 0u) << FormatCaptureStats(s);
}

}  // namespace
}  // namespace handtrack
