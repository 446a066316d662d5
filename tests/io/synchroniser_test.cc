// The synchroniser alone, with hand-made timestamps: grouping within the tolerance, incomplete
// sets dropped and counted, newest-set delivery, the bounded every-set queue, late images and
// lost cameras.
#include <gtest/gtest.h>

#include "handtrack/error.h"
#include "io/synchroniser.h"

namespace handtrack {
namespace {

// Two rgb cameras and a depth camera, 8x6.
Rig SmallRig() {
  Rig rig = DefaultRig();
  Rig small;
  for (int i : {0, 1}) small.cameras.push_back(rig.cameras[rig.RgbCameraIndices()[i]]);
  small.cameras.push_back(rig.cameras[rig.DepthCameraIndex()]);
  for (Camera& c : small.cameras) c.width = 8, c.height = 6;
  return small;
}

// Camera c's image at `t_ms`, filled with `value` so a test can tell images apart.
CapturedFrame Image(const Rig& rig, int c, double t_ms, int value) {
  CapturedFrame f;
  f.camera = c;
  const bool depth = rig.cameras[c].kind == CameraKind::kDepth;
  f.image = cv::Mat(6, 8, depth ? CV_16UC1 : CV_8UC3, cv::Scalar::all(value));
  f.host_timestamp_ns = static_cast<int64_t>(t_ms * 1e6);
  f.device_timestamp_ns = f.host_timestamp_ns + 777;
  return f;
}

SyncOptions Options(SyncOptions::Delivery delivery) {
  SyncOptions o;
  o.frame_period_s = 0.1;  // tolerance 50 ms
  o.delivery = delivery;
  o.queue_capacity = 2;
  o.clock = SyncOptions::Clock::kHost;
  return o;
}

TEST(SynchroniserTest, GroupsOneImagePerCameraWithinTheTolerance) {
  const Rig rig = SmallRig();
  Synchroniser sync(rig, Options(SyncOptions::Delivery::kEvery));
  sync.Push(Image(rig, 0, 100, 1));
  sync.Push(Image(rig, 2, 130, 3));
  LiveFrameSet set;
  EXPECT_FALSE(sync.Pop(&set, 0.0)) << "camera 1 has not delivered yet";
  sync.Push(Image(rig, 1, 110, 2));
  ASSERT_TRUE(sync.Pop(&set, 0.0));
  EXPECT_EQ(set.frame.index, 0);
  ASSERT_EQ(set.frame.rgb.size(), 2u);
  EXPECT_EQ(set.frame.rgb[0].at<cv::Vec3b>(0, 0)[0], 1);
  EXPECT_EQ(set.frame.rgb[1].at<cv::Vec3b>(0, 0)[0], 2);
  EXPECT_EQ(set.frame.depth.at<uint16_t>(0, 0), 3);
  EXPECT_TRUE(set.frame.depth_present);
  EXPECT_DOUBLE_EQ(set.frame.timestamps[2], 0.130);
  EXPECT_EQ(set.newest_host_ns, 130000000);
}

TEST(SynchroniserTest, ImagesFurtherApartThanTheToleranceAreNotASet) {
  const Rig rig = SmallRig();
  Synchroniser sync(rig, Options(SyncOptions::Delivery::kEvery));
  sync.Push(Image(rig, 0, 100, 1));
  sync.Push(Image(rig, 1, 100, 1));
  sync.Push(Image(rig, 2, 160, 1));  // 60 ms > 50 ms
  LiveFrameSet set;
  EXPECT_FALSE(sync.Pop(&set, 0.0));
  // Spread: each within 50 ms of the anchor (90) but 80 ms apart from each other.
  Synchroniser spread(rig, Options(SyncOptions::Delivery::kEvery));
  spread.Push(Image(rig, 0, 50, 1));
  spread.Push(Image(rig, 1, 130, 1));
  spread.Push(Image(rig, 2, 90, 1));
  EXPECT_FALSE(spread.Pop(&set, 0.0));
}

TEST(SynchroniserTest, DropsIncompleteSetsAndCountsThem) {
  const Rig rig = SmallRig();
  Synchroniser sync(rig, Options(SyncOptions::Delivery::kEvery));
  for (int c = 0; c < 3; ++c) sync.Push(Image(rig, c, 0, 9));  // the first set
  LiveFrameSet set;
  ASSERT_TRUE(sync.Pop(&set, 0.0));
  // Slot 100 ms: camera 1's image is lost. Slot 200 ms: complete.
  sync.Push(Image(rig, 0, 100, 1));
  sync.Push(Image(rig, 2, 100, 1));
  for (int c = 0; c < 3; ++c) sync.Push(Image(rig, c, 200, 2));
  ASSERT_TRUE(sync.Pop(&set, 0.0));
  EXPECT_EQ(set.frame.rgb[0].at<cv::Vec3b>(0, 0)[0], 2);
  EXPECT_EQ(set.frame.index, 1);
  EXPECT_FALSE(sync.Pop(&set, 0.0));
  const CaptureStats s = sync.stats();
  EXPECT_EQ(s.cameras[0].dropped, 1u);
  EXPECT_EQ(s.cameras[1].dropped, 0u);
  EXPECT_EQ(s.cameras[2].dropped, 1u);
  EXPECT_EQ(s.sets_incomplete, 1u);
  EXPECT_EQ(s.sets, 2u);
}

// With partial sets on, the slot whose camera-1 image was lost still becomes a set, of the depth
// image and camera 0's, once the next slot's first image shows that slot is over.
TEST(SynchroniserTest, PartialSetsKeepTheDepthFrameOfASlotAnRgbCameraMissed) {
  const Rig rig = SmallRig();
  SyncOptions o = Options(SyncOptions::Delivery::kEvery);
  o.partial_sets = true;
  o.queue_capacity = 8;
  Synchroniser sync(rig, o);
  for (int c = 0; c < 3; ++c) sync.Push(Image(rig, c, 0, 9));
  LiveFrameSet set;
  ASSERT_TRUE(sync.Pop(&set, 0.0));
  EXPECT_FALSE(set.partial);
  sync.Push(Image(rig, 0, 100, 1));
  sync.Push(Image(rig, 2, 101, 1));
  EXPECT_FALSE(sync.Pop(&set, 0.0)) << "the slot is not over yet: camera 1 may still come";
  sync.Push(Image(rig, 0, 170, 7));  // 0.69 periods after the depth image: not yet the next slot
  EXPECT_FALSE(sync.Pop(&set, 0.0));
  sync.Push(Image(rig, 2, 200, 2));  // the next slot: 100 ms's slot is over
  ASSERT_TRUE(sync.Pop(&set, 0.0));
  EXPECT_TRUE(set.partial);
  EXPECT_EQ(set.frame.index, 1);
  EXPECT_TRUE(set.frame.depth_present);
  EXPECT_EQ(set.frame.depth.at<uint16_t>(0, 0), 1);
  ASSERT_TRUE(set.frame.rgb_present[0]);
  EXPECT_EQ(set.frame.rgb[0].at<cv::Vec3b>(0, 0)[0], 1);
  EXPECT_FALSE(set.frame.rgb_present[1]);
  EXPECT_TRUE(set.frame.rgb[1].empty());
  EXPECT_EQ(set.present, (std::vector<bool>{true, false, true}));
  // Camera 1's image of the 100 ms slot, arriving now, is late: its set has gone.
  sync.Push(Image(rig, 1, 100, 1));
  EXPECT_EQ(sync.stats().cameras[1].late, 1u);
  // The 200 ms slot completes as usual; camera 0's 170 ms image (no slot of its own) is dropped.
  sync.Push(Image(rig, 0, 200, 2));
  sync.Push(Image(rig, 1, 200, 2));
  ASSERT_TRUE(sync.Pop(&set, 0.0));
  EXPECT_FALSE(set.partial);
  EXPECT_EQ(set.frame.index, 2);
  EXPECT_EQ(set.frame.rgb[1].at<cv::Vec3b>(0, 0)[0], 2);
  EXPECT_FALSE(sync.Pop(&set, 0.0));
  const CaptureStats s = sync.stats();
  EXPECT_EQ(s.sets, 3u);
  EXPECT_EQ(s.sets_partial, 1u);
}

// A slot without its depth image makes no set, partial or not: the depth camera is required.
TEST(SynchroniserTest, APartialSetNeedsTheDepthImage) {
  const Rig rig = SmallRig();
  SyncOptions o = Options(SyncOptions::Delivery::kEvery);
  o.partial_sets = true;
  Synchroniser sync(rig, o);
  sync.Push(Image(rig, 0, 100, 1));
  sync.Push(Image(rig, 1, 100, 1));
  for (int c : {0, 1}) sync.Push(Image(rig, c, 200, 2));
  sync.Push(Image(rig, 0, 300, 3));
  LiveFrameSet set;
  EXPECT_FALSE(sync.Pop(&set, 0.0));
  EXPECT_EQ(sync.stats().sets_partial, 0u);
  // Without partial sets (the recorder), a slot an RGB camera missed is never a set.
  Synchroniser complete(rig, Options(SyncOptions::Delivery::kEvery));
  complete.Push(Image(rig, 0, 100, 1));
  complete.Push(Image(rig, 2, 100, 1));
  complete.Push(Image(rig, 0, 200, 2));
  complete.Push(Image(rig, 2, 200, 2));
  EXPECT_FALSE(complete.Pop(&set, 0.0));
}

TEST(SynchroniserTest, NewestDeliveryHandsOnlyTheNewestSet) {
  const Rig rig = SmallRig();
  Synchroniser sync(rig, Options(SyncOptions::Delivery::kNewest));
  for (int slot = 0; slot < 4; ++slot) {
    for (int c = 0; c < 3; ++c) sync.Push(Image(rig, c, 100.0 * slot, slot));
  }
  LiveFrameSet set;
  ASSERT_TRUE(sync.Pop(&set, 0.0));
  EXPECT_EQ(set.frame.index, 3);
  EXPECT_FALSE(sync.Pop(&set, 0.0)) << "no backlog";
  EXPECT_EQ(sync.stats().sets_superseded, 3u);
}

TEST(SynchroniserTest, EveryDeliveryKeepsOrderAndCountsOverflow) {
  const Rig rig = SmallRig();
  Synchroniser sync(rig, Options(SyncOptions::Delivery::kEvery));  // capacity 2
  for (int slot = 0; slot < 4; ++slot) {
    for (int c = 0; c < 3; ++c) sync.Push(Image(rig, c, 100.0 * slot, slot));
  }
  LiveFrameSet set;
  ASSERT_TRUE(sync.Pop(&set, 0.0));
  EXPECT_EQ(set.frame.index, 0);
  ASSERT_TRUE(sync.Pop(&set, 0.0));
  EXPECT_EQ(set.frame.index, 1);
  EXPECT_FALSE(sync.Pop(&set, 0.0));
  EXPECT_EQ(sync.stats().sets_overflow, 2u);
}

TEST(SynchroniserTest, LateImagesAreCountedAndNotUsed) {
  const Rig rig = SmallRig();
  Synchroniser sync(rig, Options(SyncOptions::Delivery::kEvery));
  for (int c = 0; c < 3; ++c) sync.Push(Image(rig, c, 500, 1));
  sync.Push(Image(rig, 1, 300, 1));  // older than the set already formed
  EXPECT_EQ(sync.stats().cameras[1].late, 1u);
}

TEST(SynchroniserTest, ALostCameraIsNotWaitedFor) {
  const Rig rig = SmallRig();
  Synchroniser sync(rig, Options(SyncOptions::Delivery::kEvery));
  sync.SetCameraActive(1, false);
  sync.Push(Image(rig, 0, 100, 1));
  sync.Push(Image(rig, 2, 100, 1));
  LiveFrameSet set;
  ASSERT_TRUE(sync.Pop(&set, 0.0));
  EXPECT_FALSE(set.present[1]);
  EXPECT_FALSE(set.frame.rgb_present[1]);
  EXPECT_TRUE(set.frame.rgb[1].empty());
  EXPECT_TRUE(set.frame.rgb_present[0]);
  EXPECT_FALSE(sync.stats().cameras[1].active);
}

TEST(SynchroniserTest, DeviceClockCanBeChosen) {
  const Rig rig = SmallRig();
  SyncOptions o = Options(SyncOptions::Delivery::kEvery);
  o.clock = SyncOptions::Clock::kDevice;
  Synchroniser sync(rig, o);
  for (int c = 0; c < 3; ++c) sync.Push(Image(rig, c, 100, 1));
  LiveFrameSet set;
  ASSERT_TRUE(sync.Pop(&set, 0.0));
  EXPECT_DOUBLE_EQ(set.frame.timestamps[0], 0.100000777);
}

// Two cameras whose clocks differ by 5 s, with arrivals delayed by 1..30 ms (more than the 25 ms
// tolerance apart): once each camera has had one quick arrival (the offsets are learnt), images
// pair up by capture time, not by arrival.
TEST(SynchroniserTest, MappedClockPairsByCaptureTimeDespiteDelays) {
  Rig rig = SmallRig();
  rig.cameras.pop_back();  // two rgb cameras
  SyncOptions o = Options(SyncOptions::Delivery::kEvery);
  o.frame_period_s = 0.05;  // tolerance 25 ms: less than the delays
  o.queue_capacity = 100;
  o.clock = SyncOptions::Clock::kDeviceToHost;
  Synchroniser sync(rig, o);
  const int delay_ms[2][10] = {{1, 30, 2, 28, 30, 1, 29, 2, 30, 1}, {29, 1, 27, 2, 1, 30, 2, 29, 1, 30}};
  LiveFrameSet set;
  int sets = 0;
  for (int slot = 0; slot < 10; ++slot) {
    for (int c = 0; c < 2; ++c) {
      CapturedFrame f = Image(rig, c, 0, slot);
      const int64_t capture_ns = 1000000000LL + slot * 50000000LL;
      f.device_timestamp_ns = capture_ns + (c == 0 ? 0 : 5000000000LL - 123456789LL);
      f.host_timestamp_ns = capture_ns + delay_ms[c][slot] * 1000000LL;
      sync.Push(f);
    }
    if (slot == 3) {  // learning: every camera has had a 1-2 ms arrival
      while (sync.Pop(&set, 0.0)) {
      }
    }
    while (slot > 3 && sync.Pop(&set, 0.0)) {
      EXPECT_EQ(set.frame.rgb[0].at<cv::Vec3b>(0, 0)[0], slot);
      EXPECT_EQ(set.frame.rgb[1].at<cv::Vec3b>(0, 0)[0], slot);
      ++sets;
    }
  }
  EXPECT_EQ(sets, 6);
}

TEST(SynchroniserTest, ParsesTheClockFlag) {
  EXPECT_EQ(ParseSyncClock("device", "--sync-clock"), SyncOptions::Clock::kDevice);
  EXPECT_EQ(ParseSyncClock("host", "--sync-clock"), SyncOptions::Clock::kHost);
  EXPECT_EQ(ParseSyncClock("mapped", "--sync-clock"), SyncOptions::Clock::kDeviceToHost);
  EXPECT_THROW(ParseSyncClock("ptp", "--sync-clock"), Error);
}

}  // namespace
}  // namespace handtrack
