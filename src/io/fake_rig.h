#pragma once

#include <memory>
#include <mutex>
#include <opencv2/core.hpp>
#include <string>
#include <vector>

#include "rig/rig.h"

typedef struct _ArvGvFakeCamera ArvGvFakeCamera;

namespace handtrack {

struct FakeRigOptions {
  // The first camera listens on 127.0.0.<first_host>, the next on <first_host + 1>, ... (one GigE
  // Vision fake per address: Aravis's fake binds the GVCP port of its address).
  int first_host = 2;
  std::string network = "127.0.0.";  // must stay on loopback: tests never leave 127.0.0.0/8
  double fps = 10.0;                 // the frame_rate written into the rig
  double loss_permille = 0.0;        // GVSP packets dropped on purpose, per thousand
  int packet_size = 8192;            // the packet_size written into the rig (loopback MTU is 64 KB)
};

// Serves a dataset as a rig of GigE Vision fake cameras over loopback (Aravis's
// ArvGvFakeCamera: real GVCP and GVSP packets), one per camera of the dataset's rig.
//
// All cameras show the same dataset frame at the same time: frame = slot mod N, where slot counts
// frame periods on the fakes' common clock from the moment every camera is streaming (before
// that, every camera shows frame 0, so the first complete set a client sees is frame 0). Each
// image's timestamp is the start of its slot, so images of one frame carry one timestamp on
// every camera, however late a fake thread ran. When no camera has sent anything for a second
// the count starts again for the next client.
class FakeRig {
 public:
  // Loads every image of `dataset_dir` (so serving costs a copy, not a PNG decode) and starts
  // the fakes. Throws handtrack::Error naming the address a fake cannot listen on.
  FakeRig(const std::string& dataset_dir, const FakeRigOptions& options);
  // Images in memory instead of a directory: frames[f][c] is camera c's (rig order) image of
  // frame f, CV_8UC3 BGR or CV_16UC1.
  FakeRig(const Rig& rig, std::vector<std::vector<cv::Mat>> frames, const FakeRigOptions& options);
  ~FakeRig();
  FakeRig(const FakeRig&) = delete;
  FakeRig& operator=(const FakeRig&) = delete;

  // The dataset's rig with each camera's `source:` block opening its fake (address, pixel
  // format, region, frame rate, packet size; packet resend left to the camera, see
  // docs/live-capture.md).
  const Rig& rig() const { return rig_; }
  int frame_count() const { return static_cast<int>(frames_.size()); }
  // Withdraws camera `index`'s control channel, as a camera that drops its client would.
  void WithdrawControl(int index);
  // Stops the fake of camera `index` for good (a camera that goes dark).
  void StopCamera(int index);
  // How many images each fake has produced.
  std::vector<long> served() const;

  struct Fill;  // per-camera fill-pattern data; must outlive the fakes (aravis.md)

 private:
  void StartFakes(const FakeRigOptions& options);
  friend void FakeRigFill(void* buffer, void* data, unsigned exposure, unsigned gain, int format);

  Rig rig_;
  std::vector<std::vector<std::vector<unsigned char>>> frames_;  // [frame][camera] wire bytes
  std::vector<ArvGvFakeCamera*> fakes_;
  std::vector<unsigned> aliases_;  // the fakes' addresses (network order), see fake_rig.cc
  std::vector<std::unique_ptr<Fill>> fills_;
  // The shared slot clock.
  mutable std::mutex mutex_;
  std::vector<bool> seen_;
  bool started_ = false;
  long long start_slot_ = 0;
  long long newest_slot_ = 0;         // the newest slot any camera has filled
  std::vector<long long> last_slot_;  // per camera, the slot of its last image
  std::vector<long long> last_fill_us_;  // per camera, when it last filled an image (real time)
  std::vector<long> served_;
};

}  // namespace handtrack
