#include "io/synchroniser.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>

#include "handtrack/error.h"

namespace handtrack {

Synchroniser::Synchroniser(const Rig& rig, const SyncOptions& options)
    : rig_(rig), options_(options) {
  tolerance_ns_ = static_cast<int64_t>(options.tolerance_fraction * options.frame_period_s * 1e9);
  pending_.resize(rig.cameras.size());
  active_.assign(rig.cameras.size(), true);
  offset_ns_.assign(rig.cameras.size(), 0);
  has_offset_.assign(rig.cameras.size(), false);
  last_set_absent_.assign(rig.cameras.size(), false);
  if (options.partial_sets && !(options.partial_wait_fraction > 0.0)) {
    throw Error("synchroniser: partial_wait_fraction must be positive");
  }
  stats_.cameras.resize(rig.cameras.size());
  for (const Camera& c : rig.cameras) stats_.names.push_back(c.name);
}

SyncOptions::Clock ParseSyncClock(const std::string& text, const std::string& flag) {
  if (text == "device") return SyncOptions::Clock::kDevice;
  if (text == "host") return SyncOptions::Clock::kHost;
  if (text == "mapped") return SyncOptions::Clock::kDeviceToHost;
  throw Error(flag + ": '" + text + "' is not device, host or mapped");
}

int64_t Synchroniser::SyncTimestamp(const CapturedFrame& f) {
  switch (options_.clock) {
    case SyncOptions::Clock::kDevice: return f.device_timestamp_ns;
    case SyncOptions::Clock::kHost: return f.host_timestamp_ns;
    case SyncOptions::Clock::kDeviceToHost: break;
  }
  const int64_t difference = f.host_timestamp_ns - f.device_timestamp_ns;
  const int c = f.camera;
  if (!has_offset_[c]) {
    offset_ns_[c] = difference;
    has_offset_[c] = true;
  } else {
    const int64_t before = offset_ns_[c];
    offset_ns_[c] = std::min(offset_ns_[c] + options_.drift_ns_per_frame, difference);
    if (offset_ns_[c] < before) {
      // A less-delayed image: the waiting images of this camera were stamped too late.
      for (CapturedFrame& waiting : pending_[c]) waiting.sync_timestamp_ns = waiting.device_timestamp_ns + offset_ns_[c];
    }
  }
  return f.device_timestamp_ns + offset_ns_[c];
}

void Synchroniser::Push(CapturedFrame frame) {
  std::unique_lock lock(mutex_);
  const int c = frame.camera;
  if (c < 0 || c >= static_cast<int>(pending_.size()) || closed_) return;
  CameraCounters& counters = stats_.cameras[c];
  frame.sync_timestamp_ns = SyncTimestamp(frame);
  const bool slot_gone = last_set_absent_[c] && std::llabs(Stamp(frame) - last_set_anchor_ns_) <= tolerance_ns_;
  if (any_set_ && (Stamp(frame) < last_set_ns_ - tolerance_ns_ || slot_gone)) {
    ++counters.late;  // its set has gone already
    return;
  }
  pending_[c].push_back(std::move(frame));
  if (static_cast<int>(pending_[c].size()) > options_.history) {
    pending_[c].pop_front();
    ++(any_set_ ? counters.dropped : counters.warmup);
  }
  const int64_t newest = Stamp(pending_[c].back());
  std::vector<LiveFrameSet> sets;
  LiveFrameSet set;
  if (TryFormSet(c, &set)) sets.push_back(std::move(set));
  while (options_.partial_sets && TryFormPartialSet(newest, &set)) sets.push_back(std::move(set));
  lock.unlock();
  for (LiveFrameSet& s : sets) Deliver(std::move(s));
}

// The oldest waiting depth image whose slot is over (an image `partial_wait_fraction` periods
// newer has arrived), with the nearest image of each active RGB camera within the tolerance.
bool Synchroniser::TryFormPartialSet(int64_t newest, LiveFrameSet* out) {
  const int d = rig_.DepthCameraIndex();
  if (d < 0 || !active_[d] || pending_[d].empty()) return false;
  const int64_t wait_ns = static_cast<int64_t>(options_.partial_wait_fraction * options_.frame_period_s * 1e9);
  const int64_t anchor = Stamp(pending_[d].front());
  if (newest - anchor < wait_ns) return false;
  const size_t n = pending_.size();
  std::vector<int> chosen(n, -1);
  chosen[d] = 0;
  for (size_t k = 0; k < n; ++k) {
    if (!active_[k] || static_cast<int>(k) == d) continue;
    int64_t best_dt = std::numeric_limits<int64_t>::max();
    for (size_t i = 0; i < pending_[k].size(); ++i) {
      const int64_t dt = std::llabs(Stamp(pending_[k][i]) - anchor);
      if (dt < best_dt && dt <= tolerance_ns_) best_dt = dt, chosen[k] = static_cast<int>(i);
    }
  }
  // The spread of a set stays within the tolerance: the images farthest from the depth image go.
  while (true) {
    int64_t lo = anchor, hi = anchor;
    int farthest = -1;
    int64_t farthest_dt = -1;
    for (size_t k = 0; k < n; ++k) {
      if (chosen[k] < 0) continue;
      const int64_t t = Stamp(pending_[k][chosen[k]]);
      lo = std::min(lo, t), hi = std::max(hi, t);
      if (std::llabs(t - anchor) > farthest_dt) farthest_dt = std::llabs(t - anchor), farthest = static_cast<int>(k);
    }
    if (hi - lo <= tolerance_ns_) {
      TakeSet(chosen, lo, out);
      out->partial = true;
      ++stats_.sets_partial;
      for (size_t k = 0; k < n; ++k) last_set_absent_[k] = active_[k] && chosen[k] < 0;
      last_set_anchor_ns_ = anchor;
      return true;
    }
    chosen[farthest] = -1;
  }
}

// The newest image of `anchor_camera` against the nearest image of every other active camera.
bool Synchroniser::TryFormSet(int anchor_camera, LiveFrameSet* out) {
  const size_t n = pending_.size();
  const int64_t anchor = Stamp(pending_[anchor_camera].back());
  std::vector<int> chosen(n, -1);
  int64_t lo = anchor, hi = anchor;
  for (size_t k = 0; k < n; ++k) {
    if (!active_[k]) continue;
    int best = -1;
    int64_t best_dt = std::numeric_limits<int64_t>::max();
    for (size_t i = 0; i < pending_[k].size(); ++i) {
      const int64_t dt = std::llabs(Stamp(pending_[k][i]) - anchor);
      if (dt < best_dt) best_dt = dt, best = static_cast<int>(i);
    }
    if (best < 0 || best_dt > tolerance_ns_) return false;
    chosen[k] = best;
    lo = std::min(lo, Stamp(pending_[k][best]));
    hi = std::max(hi, Stamp(pending_[k][best]));
  }
  if (hi - lo > tolerance_ns_) return false;

  TakeSet(chosen, lo, out);
  std::fill(last_set_absent_.begin(), last_set_absent_.end(), false);
  return true;
}

// Takes the chosen images (index into each camera's pending images, -1: none) into a set; older
// images of those cameras missed their set for good.
void Synchroniser::TakeSet(const std::vector<int>& chosen, int64_t lo, LiveFrameSet* out) {
  const size_t n = pending_.size();
  *out = LiveFrameSet();
  out->present.assign(n, false);
  out->frame.timestamps.assign(n, 0.0);
  const std::vector<int> rgb = rig_.RgbCameraIndices();
  out->frame.rgb.assign(rgb.size(), cv::Mat());
  out->frame.rgb_present.assign(rgb.size(), false);
  uint64_t discarded = 0;
  for (size_t k = 0; k < n; ++k) {
    if (chosen[k] < 0) continue;
    CapturedFrame f = std::move(pending_[k][chosen[k]]);
    const uint64_t older = static_cast<uint64_t>(chosen[k]);
    (any_set_ ? stats_.cameras[k].dropped : stats_.cameras[k].warmup) += older;
    discarded = std::max(discarded, older);
    pending_[k].erase(pending_[k].begin(), pending_[k].begin() + chosen[k] + 1);
    out->present[k] = true;
    out->frame.timestamps[k] = Stamp(f) * 1e-9;
    out->newest_host_ns = std::max(out->newest_host_ns, f.host_timestamp_ns);
    if (rig_.cameras[k].kind == CameraKind::kDepth) {
      out->frame.depth = std::move(f.image);
      out->frame.depth_present = true;
    } else {
      const size_t slot = std::find(rgb.begin(), rgb.end(), static_cast<int>(k)) - rgb.begin();
      out->frame.rgb[slot] = std::move(f.image);
      out->frame.rgb_present[slot] = true;
    }
  }
  if (any_set_) stats_.sets_incomplete += discarded;
  any_set_ = true;
  last_set_ns_ = lo;
  out->frame.index = next_index_++;
  ++stats_.sets;
}

void Synchroniser::Deliver(LiveFrameSet set) {
  {
    std::lock_guard lock(mutex_);
    if (options_.delivery == SyncOptions::Delivery::kNewest) {
      stats_.sets_superseded += out_.size();
      out_.clear();
      out_.push_back(std::move(set));
    } else if (static_cast<int>(out_.size()) >= options_.queue_capacity) {
      ++stats_.sets_overflow;
    } else {
      out_.push_back(std::move(set));
    }
  }
  ready_.notify_one();
}

void Synchroniser::SetCameraActive(int camera, bool active) {
  std::lock_guard lock(mutex_);
  if (camera < 0 || camera >= static_cast<int>(active_.size())) return;
  active_[camera] = active;
  stats_.cameras[camera].active = active;
  if (!active) pending_[camera].clear();
}

bool Synchroniser::Pop(LiveFrameSet* out, double timeout_s) {
  std::unique_lock lock(mutex_);
  const auto deadline = std::chrono::steady_clock::now() +
                        std::chrono::duration_cast<std::chrono::steady_clock::duration>(
                            std::chrono::duration<double>(timeout_s));
  if (!ready_.wait_until(lock, deadline, [this] { return closed_ || !out_.empty(); })) return false;
  if (out_.empty()) return false;
  *out = std::move(out_.front());
  out_.pop_front();
  ++stats_.sets_delivered;
  return true;
}

void Synchroniser::Close() {
  {
    std::lock_guard lock(mutex_);
    closed_ = true;
  }
  ready_.notify_all();
}

CaptureStats Synchroniser::stats() const {
  std::lock_guard lock(mutex_);
  return stats_;
}

}  // namespace handtrack
