#include "io/rig_capture.h"

#include <algorithm>
#include <chrono>
#include <condition_variable>
#include <cstdio>
#include <sstream>

#include "handtrack/error.h"

namespace handtrack {
namespace {

int64_t NowNs() {
  return std::chrono::duration_cast<std::chrono::nanoseconds>(
             std::chrono::steady_clock::now().time_since_epoch())
      .count();
}

}  // namespace

RigCapture::RigCapture(Rig rig, const RigCaptureOptions& options) : rig_(std::move(rig)), options_(options) {
  double rate = 0.0;
  for (const Camera& c : rig_.cameras) {
    rate = std::max(rate, c.source_options.frame_rate);
    software_trigger_ = software_trigger_ || c.source_options.trigger == TriggerMode::kSoftware;
  }
  if (!(options_.sync.frame_period_s > 0.0)) options_.sync.frame_period_s = rate > 0.0 ? 1.0 / rate : 1.0 / 30.0;
  if (!(options_.stop_timeout_s >= 0.0)) throw Error("rig capture: stop_timeout_s must be >= 0");
  period_s_ = options_.sync.frame_period_s;
  const size_t n = rig_.cameras.size();
  lost_.assign(n, false);
  next_reconnect_ns_.assign(n, 0);
  lost_count_.assign(n, 0);
  reconnect_count_.assign(n, 0);
  lost_at_s_.assign(n, {});
}

RigCapture::~RigCapture() { Stop(); }

void RigCapture::Start() {
  sync_ = std::make_shared<Synchroniser>(rig_, options_.sync);
  // The stream threads hold the synchroniser, not this object: a camera left closing after Stop
  // may still deliver an image, which the closed synchroniser then drops.
  std::weak_ptr<Synchroniser> sink = sync_;
  for (size_t i = 0; i < rig_.cameras.size(); ++i) {
    auto slot = std::make_shared<Slot>();
    slot->camera = std::make_shared<AravisCamera>(rig_.cameras[i], static_cast<int>(i), [sink](CapturedFrame f) {
      if (const std::shared_ptr<Synchroniser> s = sink.lock()) s->Push(std::move(f));
    });
    slots_.push_back(std::move(slot));
  }
  // Open every camera before streaming any: a camera missing at start is an error naming it.
  for (auto& s : slots_) s->camera->Open();
  for (size_t i = 0; i < slots_.size(); ++i) {
    if (rig_.cameras[i].kind == CameraKind::kDepth) rig_.cameras[i].depth_unit_mm = slots_[i]->camera->depth_unit_mm();
  }
  for (auto& s : slots_) s->camera->Start();
  start_ns_ = NowNs();
  running_ = true;
  monitor_ = std::thread([this] { Monitor(); });
}

void RigCapture::Event(const std::string& line) {
  std::lock_guard lock(mutex_);
  events_.push_back(line);
}

double RigCapture::SecondsSinceStart(int64_t now_ns) const { return (now_ns - start_ns_) * 1e-9; }

// One attempt to bring lost camera i back, on a thread of its own: Aravis can block for seconds
// on a camera that does not answer, and neither the monitor nor Stop may wait that long.
void RigCapture::Reopen(size_t i) {
  std::shared_ptr<Slot> slot = slots_[i];
  slot->reopening = true;
  std::thread([slot] {
    std::lock_guard operating(slot->operating);
    try {
      slot->camera->Close();
      if (!slot->stopping) {
        slot->camera->Open();
        slot->camera->Start();
      }
      if (slot->stopping) {
        slot->camera->Close();
      } else {
        slot->reopened = true;
      }
    } catch (const Error&) {
      slot->camera->Close();  // tried again later
    }
    slot->reopening = false;
  }).detach();
}

// Runs beside the stream threads: it only reads flags and starts threads, so it never blocks on
// a camera. Aravis calls that reconfigure a camera happen in Start, Reopen and Stop, never in a
// stream or heartbeat callback (../shared/notes/aravis.md).
void RigCapture::Monitor() {
  int64_t next_trigger = NowNs();
  while (running_) {
    const int64_t now = NowNs();
    if (software_trigger_ && now >= next_trigger) {
      for (size_t i = 0; i < slots_.size(); ++i) {
        if (lost_[i]) continue;
        std::unique_lock operating(slots_[i]->operating, std::try_to_lock);
        if (operating.owns_lock()) slots_[i]->camera->SoftwareTrigger();
      }
      next_trigger += static_cast<int64_t>(period_s_ * 1e9);
    }
    for (size_t i = 0; i < slots_.size(); ++i) {
      Slot& slot = *slots_[i];
      const AravisCamera& cam = *slot.camera;
      const double timeout_s = rig_.cameras[i].source_options.frame_timeout_s;
      if (!lost_[i]) {
        const bool silent = (now - cam.last_frame_host_ns()) * 1e-9 > timeout_s;
        if (cam.control_lost() || silent) {
          const double at = SecondsSinceStart(now);
          {
            std::lock_guard lock(mutex_);
            lost_[i] = true;
            ++lost_count_[i];
            if (lost_at_s_[i].size() < CameraCounters::kMaxLossTimes) lost_at_s_[i].push_back(at);
          }
          sync_->SetCameraActive(static_cast<int>(i), false);
          char buffer[96];
          std::snprintf(buffer, sizeof buffer, "no frame for %.1f s", timeout_s);
          char when[48];
          std::snprintf(when, sizeof when, " at %.1f s", at);
          Event(cam.Label() + " lost" + when + ": " + (cam.control_lost() ? std::string("control channel lost") : buffer) +
                "; going on without it");
          next_reconnect_ns_[i] = now + static_cast<int64_t>(options_.reconnect_interval_s * 1e9);
        }
      } else if (slot.reopened) {
        slot.reopened = false;
        {
          std::lock_guard lock(mutex_);
          lost_[i] = false;
          ++reconnect_count_[i];
        }
        sync_->SetCameraActive(static_cast<int>(i), true);
        Event(cam.Label() + " reconnected");
      } else if (options_.reconnect_interval_s > 0.0 && now >= next_reconnect_ns_[i] && !slot.reopening) {
        next_reconnect_ns_[i] = now + static_cast<int64_t>(options_.reconnect_interval_s * 1e9);
        Reopen(i);
      }
    }
    std::this_thread::sleep_for(std::chrono::duration<double>(options_.monitor_interval_s));
  }
}

bool RigCapture::Next(LiveFrameSet* out, double timeout_s) { return sync_ && sync_->Pop(out, timeout_s); }

std::vector<std::string> RigCapture::TakeEvents() {
  std::lock_guard lock(mutex_);
  std::vector<std::string> out;
  out.swap(events_);
  return out;
}

CaptureStats RigCapture::stats() const {
  CaptureStats s = sync_ ? sync_->stats() : CaptureStats();
  std::lock_guard lock(mutex_);
  for (size_t i = 0; i < slots_.size() && i < s.cameras.size(); ++i) {
    const CameraCounters c = slots_[i]->camera->counters();
    s.cameras[i].frames = c.frames;
    s.cameras[i].failed = c.failed;
    s.cameras[i].failed_by_status = c.failed_by_status;
    s.cameras[i].underruns = c.underruns;
    s.cameras[i].resent_packets = c.resent_packets;
    s.cameras[i].missing_packets = c.missing_packets;
    s.cameras[i].lost = lost_count_[i];
    s.cameras[i].lost_at_s = lost_at_s_[i];
    s.cameras[i].reconnects = reconnect_count_[i];
    s.cameras[i].active = !lost_[i];
  }
  return s;
}

int RigCapture::active_cameras() const {
  std::lock_guard lock(mutex_);
  int n = 0;
  for (bool l : lost_) n += l ? 0 : 1;
  return n;
}

// Every camera closes on its own thread at once; Stop waits for them until stop_timeout_s and
// leaves the rest closing (they hold their slot, so nothing they touch goes away).
void RigCapture::Stop() {
  running_ = false;
  if (monitor_.joinable()) monitor_.join();
  if (sync_) sync_->Close();
  if (stopped_ || slots_.empty()) return;
  stopped_ = true;
  struct Latch {
    std::mutex mutex;
    std::condition_variable done;
    std::vector<bool> closed;
  };
  auto latch = std::make_shared<Latch>();
  latch->closed.assign(slots_.size(), false);
  for (size_t i = 0; i < slots_.size(); ++i) {
    slots_[i]->stopping = true;
    std::thread([slot = slots_[i], latch, i] {
      {
        std::lock_guard operating(slot->operating);
        slot->camera->Close();
      }
      std::lock_guard lock(latch->mutex);
      latch->closed[i] = true;
      latch->done.notify_all();
    }).detach();
  }
  std::unique_lock lock(latch->mutex);
  latch->done.wait_for(lock, std::chrono::duration<double>(options_.stop_timeout_s), [&] {
    return std::all_of(latch->closed.begin(), latch->closed.end(), [](bool c) { return c; });
  });
  left_closing_.clear();
  for (size_t i = 0; i < slots_.size(); ++i) {
    if (!latch->closed[i]) left_closing_.push_back(slots_[i]->camera->Label());
  }
}

std::string FormatCaptureStats(const CaptureStats& s) {
  std::ostringstream out;
  out << "sets: " << s.sets << " formed, " << s.sets_delivered << " delivered, " << s.sets_superseded
      << " superseded by newer, " << s.sets_overflow << " refused (queue full), " << s.sets_incomplete
      << " incomplete, " << s.sets_partial << " partial (without some RGB camera's image)\n";
  for (size_t i = 0; i < s.cameras.size(); ++i) {
    const CameraCounters& c = s.cameras[i];
    out << "  " << (i < s.names.size() ? s.names[i] : std::to_string(i)) << ": " << c.frames << " frames, "
        << c.failed << " failed";
    if (!c.failed_by_status.empty()) {
      out << " (";
      bool first = true;
      for (const auto& [status, n] : c.failed_by_status) {
        out << (first ? "" : ", ") << status << " " << n;
        first = false;
      }
      out << ")";
    }
    out << ", " << c.resent_packets << " packets resent, " << c.missing_packets << " missing, " << c.underruns
        << " underruns, " << c.dropped << " dropped, " << c.late << " late, " << c.warmup << " before the first set, "
        << c.lost << " lost, " << c.reconnects << " reconnects" << (c.active ? "" : " [LOST]") << "\n";
  }
  return out.str();
}

}  // namespace handtrack
