// Live capture costs. Synchronisation overhead per FrameSet (the Synchroniser alone, and with the
// per-image copy a camera's stream thread does), and the frame rate that six GigE Vision fakes on
// loopback reach at 320x240 and 640x480 (real GVCP/GVSP through Aravis, 127.0.0.x only).
#include <benchmark/benchmark.h>

#include <chrono>
#include <opencv2/imgproc.hpp>

#include "io/fake_rig.h"
#include "io/rig_capture.h"
#include "io/synchroniser.h"

namespace handtrack {
namespace {

Rig RigOfSize(int width, int height) {
  Rig rig = DefaultRig();
  for (Camera& c : rig.cameras) {
    c.K(0, 0) *= width / 320.0, c.K(1, 1) *= height / 240.0;
    c.K(0, 2) = (width - 1) / 2.0, c.K(1, 2) = (height - 1) / 2.0;
    c.width = width, c.height = height;
  }
  return rig;
}

std::vector<cv::Mat> Images(const Rig& rig) {
  std::vector<cv::Mat> out;
  for (const Camera& c : rig.cameras) {
    cv::Mat m(c.height, c.width, c.kind == CameraKind::kDepth ? CV_16UC1 : CV_8UC3);
    cv::randu(m, 0, 255);
    out.push_back(m);
  }
  return out;
}

// One image per camera, image_of(c), stamped t on the device clock and 1 ms later on the host's;
// then the set they form.
template <typename ImageOf>
bool PushAndPop(Synchroniser* sync, const Rig& rig, int64_t t, const ImageOf& image_of, LiveFrameSet* set) {
  for (size_t c = 0; c < rig.cameras.size(); ++c) {
    CapturedFrame f;
    f.camera = static_cast<int>(c);
    f.image = image_of(c);
    f.device_timestamp_ns = t;
    f.host_timestamp_ns = t + 1000000;
    sync->Push(std::move(f));
  }
  return sync->Pop(set, 0.0);
}

// Grouping six images into a set and handing it over (images shared, not copied).
void BM_SynchroniserPerFrameSet(benchmark::State& state) {
  const Rig rig = DefaultRig();
  const std::vector<cv::Mat> images = Images(rig);
  SyncOptions options;
  options.clock = SyncOptions::Clock::kDeviceToHost;
  Synchroniser sync(rig, options);
  int64_t t = 0;
  LiveFrameSet set;
  for (auto _ : state) {
    t += 33333333;
    benchmark::DoNotOptimize(PushAndPop(&sync, rig, t, [&](size_t c) { return images[c]; }, &set));
  }
  state.counters["sets/s"] = benchmark::Counter(static_cast<double>(state.iterations()), benchmark::Counter::kIsRate);
}
BENCHMARK(BM_SynchroniserPerFrameSet)->Unit(benchmark::kMicrosecond);

// The same with what a stream thread adds per image: RGB8 -> BGR conversion or the depth copy
// out of the Aravis buffer (AravisCamera::HandleBuffer), i.e. capture + synchronisation.
void BM_CaptureAndSynchronisePerFrameSet(benchmark::State& state) {
  const Rig rig = RigOfSize(static_cast<int>(state.range(0)), static_cast<int>(state.range(1)));
  const std::vector<cv::Mat> wire = Images(rig);
  Synchroniser sync(rig, SyncOptions());
  int64_t t = 0;
  LiveFrameSet set;
  for (auto _ : state) {
    t += 33333333;
    const auto received = [&](size_t c) {
      cv::Mat image;
      if (rig.cameras[c].kind == CameraKind::kDepth) {
        image = wire[c].clone();
      } else {
        cv::cvtColor(wire[c], image, cv::COLOR_RGB2BGR);
      }
      return image;
    };
    benchmark::DoNotOptimize(PushAndPop(&sync, rig, t, received, &set));
  }
}
BENCHMARK(BM_CaptureAndSynchronisePerFrameSet)->Args({320, 240})->Args({640, 480})->Unit(benchmark::kMicrosecond);

// Six fakes asked for `fps`, read by RigCapture for 3 s: complete sets per second, and the
// images lost on the way (counters). One iteration: the fakes' rate is the measurement.
void BM_SixFakeCamerasFrameRate(benchmark::State& state) {
  const Rig rig = RigOfSize(static_cast<int>(state.range(0)), static_cast<int>(state.range(1)));
  FakeRigOptions fake_options;
  fake_options.first_host = state.range(0) == 320 ? 110 : 120;
  fake_options.fps = static_cast<double>(state.range(2));
  for (auto _ : state) {
    FakeRig fakes(rig, {Images(rig)}, fake_options);
    RigCaptureOptions options;
    options.sync.delivery = SyncOptions::Delivery::kEvery;
    options.sync.queue_capacity = 1000;
    options.sync.clock = SyncOptions::Clock::kDevice;
    RigCapture capture(fakes.rig(), options);
    capture.Start();
    LiveFrameSet set;
    while (capture.Next(&set, 0.0)) {
    }
    const CaptureStats before = capture.stats();
    const auto start = std::chrono::steady_clock::now();
    int sets = 0;
    while (std::chrono::steady_clock::now() - start < std::chrono::seconds(3)) sets += capture.Next(&set, 0.1) ? 1 : 0;
    const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    const CaptureStats after = capture.stats();
    capture.Stop();
    double images = 0, failed = 0;
    for (size_t c = 0; c < after.cameras.size(); ++c) {
      images += after.cameras[c].frames - before.cameras[c].frames;
      failed += after.cameras[c].failed - before.cameras[c].failed;
    }
    state.counters["sets_per_s"] = sets / seconds;
    state.counters["images_per_s_per_camera"] = images / seconds / after.cameras.size();
    state.counters["failed_per_s"] = failed / seconds;
    state.counters["asked_fps"] = fake_options.fps;
  }
}
BENCHMARK(BM_SixFakeCamerasFrameRate)
    ->Args({320, 240, 30})->Args({320, 240, 120})->Args({640, 480, 30})->Args({640, 480, 120})
    ->Iterations(1)->Unit(benchmark::kMillisecond)->UseRealTime();

}  // namespace
}  // namespace handtrack

BENCHMARK_MAIN();
