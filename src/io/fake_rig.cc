#include "io/fake_rig.h"

#include <arpa/inet.h>
#include <arv.h>
#include <dlfcn.h>
#include <ifaddrs.h>
#include <net/if.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <map>
#include <set>
#include <opencv2/imgproc.hpp>

#include "handtrack/error.h"
#include "io/dataset.h"

namespace handtrack {

struct FakeRig::Fill {
  FakeRig* rig = nullptr;
  int camera = 0;
  ArvFakeCamera* fake = nullptr;
};

namespace {

// A new client's images start from frame 0 again after this long without any image.
constexpr long long kSessionGapUs = 1000000LL;
// How early a fake may wake before the multiple of its period that it sleeps for.
constexpr long long kEarlyWakeUs = 200;

// The bytes a camera sends for one image: RGB8 for rgb cameras, Mono16 little endian for depth.
std::vector<unsigned char> WireBytes(const cv::Mat& image, const Camera& camera, int frame) {
  if (image.cols != camera.width || image.rows != camera.height) {
    throw Error("camera '" + camera.name + "': frame " + std::to_string(frame) + " is " +
                std::to_string(image.cols) + "x" + std::to_string(image.rows) + ", the rig says " +
                std::to_string(camera.width) + "x" + std::to_string(camera.height));
  }
  cv::Mat wire;
  if (camera.kind == CameraKind::kDepth) {
    if (image.type() != CV_16UC1) throw Error("camera '" + camera.name + "': depth must be 16-bit");
    wire = image;
  } else {
    if (image.type() != CV_8UC3) throw Error("camera '" + camera.name + "': colour must be 8-bit BGR");
    cv::cvtColor(image, wire, cv::COLOR_BGR2RGB);
  }
  if (!wire.isContinuous()) wire = wire.clone();
  return std::vector<unsigned char>(wire.data, wire.data + wire.total() * wire.elemSize());
}

}  // namespace

// Loopback aliases. Aravis's GigE Vision fake listens on a network interface that it finds by
// name or address in getifaddrs(); Linux answers on every 127.0.0.0/8 address through `lo`, but
// only 127.0.0.1 is listed, so only one fake could run. While a FakeRig serves 127.0.0.x, this
// process's getifaddrs() also lists each such address as a /32 entry of `lo` (its broadcast
// address itself, so the fake opens no subnet-discovery socket that the others would share).
// Nothing else changes: the list of other processes, and every real interface, stay as they are.
namespace {

std::mutex alias_mutex;
std::set<in_addr_t>& Aliases() {
  static std::set<in_addr_t> aliases;
  return aliases;
}
std::map<ifaddrs*, void*>& AliasBlocks() {  // list head -> the block holding its alias entries
  static std::map<ifaddrs*, void*> blocks;
  return blocks;
}

struct AliasEntry {
  ifaddrs entry;
  sockaddr_in addr, netmask, broadcast;
};

void AddAlias(in_addr_t a) {
  std::lock_guard lock(alias_mutex);
  Aliases().insert(a);
}
void RemoveAlias(in_addr_t a) {
  std::lock_guard lock(alias_mutex);
  Aliases().erase(a);
}

}  // namespace
}  // namespace handtrack

extern "C" int getifaddrs(ifaddrs** out) {
  using Fn = int (*)(ifaddrs**);
  static Fn real = reinterpret_cast<Fn>(dlsym(RTLD_NEXT, "getifaddrs"));
  if (real == nullptr) return -1;
  const int r = real(out);
  if (r != 0 || out == nullptr || *out == nullptr) return r;
  std::lock_guard lock(handtrack::alias_mutex);
  const auto& aliases = handtrack::Aliases();
  if (aliases.empty()) return r;
  auto* block = static_cast<handtrack::AliasEntry*>(calloc(aliases.size(), sizeof(handtrack::AliasEntry)));
  if (block == nullptr) return r;
  ifaddrs* tail = *out;
  while (tail->ifa_next != nullptr) tail = tail->ifa_next;
  static char lo_name[] = "lo";
  size_t i = 0;
  for (in_addr_t a : aliases) {
    handtrack::AliasEntry& e = block[i++];
    for (sockaddr_in* s : {&e.addr, &e.netmask, &e.broadcast}) s->sin_family = AF_INET;
    e.addr.sin_addr.s_addr = a;
    e.broadcast.sin_addr.s_addr = a;
    e.netmask.sin_addr.s_addr = 0xffffffffu;
    e.entry.ifa_name = lo_name;
    e.entry.ifa_flags = IFF_UP | IFF_LOOPBACK | IFF_RUNNING;
    e.entry.ifa_addr = reinterpret_cast<sockaddr*>(&e.addr);
    e.entry.ifa_netmask = reinterpret_cast<sockaddr*>(&e.netmask);
    e.entry.ifa_broadaddr = reinterpret_cast<sockaddr*>(&e.broadcast);
    tail->ifa_next = &e.entry;
    tail = &e.entry;
  }
  handtrack::AliasBlocks()[*out] = block;
  return r;
}

extern "C" void freeifaddrs(ifaddrs* list) {
  using Fn = void (*)(ifaddrs*);
  static Fn real = reinterpret_cast<Fn>(dlsym(RTLD_NEXT, "freeifaddrs"));
  {
    std::lock_guard lock(handtrack::alias_mutex);
    auto it = handtrack::AliasBlocks().find(list);
    if (it != handtrack::AliasBlocks().end()) {
      free(it->second);
      handtrack::AliasBlocks().erase(it);
    }
  }
  if (real != nullptr) real(list);
}

namespace handtrack {

// The fill-pattern callback: runs in the fake's thread once per image.
//
// Each fake wakes on a multiple of its frame period on the real-time clock and stamps the image
// with the time it filled it, which a loaded host delays by any amount. Numbering images by that
// stamp lets two fakes that fill the same wake-up disagree on the frame, and the client then
// pairs images of different frames. So the callback names the period it belongs to (the slot),
// shows that slot's frame, and restamps the image with the slot's start: content and timestamp
// agree by construction, and every fake that fills slot s sends frame (s - start) with the same
// timestamp. A fake that runs a whole period late skips a slot: that set is incomplete at the
// client, which counts it, as a real camera's lost frame.
void FakeRigFill(void* arv_buffer, void* data, unsigned /*exposure*/, unsigned /*gain*/, int /*format*/) {
  ArvBuffer* buffer = static_cast<ArvBuffer*>(arv_buffer);
  FakeRig::Fill* fill = static_cast<FakeRig::Fill*>(data);
  FakeRig* rig = fill->rig;
  guint32 period_register = 0;
  arv_fake_camera_read_register(fill->fake, ARV_FAKE_CAMERA_REGISTER_ACQUISITION_FRAME_PERIOD_US, &period_register);
  const long long period_us = std::max<long long>(1, period_register);
  long long previous_fill_us = 0;
  {
    std::lock_guard lock(rig->mutex_);
    previous_fill_us = rig->last_fill_us_[fill->camera];
  }
  // A fake fills its first image the moment the client starts acquisition, anywhere in a period,
  // and sleeps to the next multiple only after sending it. Filled just before a multiple, that
  // image ends its slot and the sending carries the fake past the next wake-up: the stream's
  // second slot has no image from this camera and the client's second set is incomplete. So a
  // stream's first image (none from this camera for a session gap, or two periods if longer)
  // waits for the next multiple and is sent on the grid like every later one. A merely late
  // wake-up never waits: that would turn lateness into a lost image.
  const long long start_us = g_get_real_time();
  if (start_us - previous_fill_us > std::max(kSessionGapUs, 2 * period_us)) {
    g_usleep(period_us - start_us % period_us);
  }
  long long slot = 0;
  long frame = 0;
  {
    std::lock_guard lock(rig->mutex_);
    // Read under the lock: a fake that read the clock and then waited for the lock could register
    // an older slot after another fake had already started the count from a newer one.
    const long long now_us = g_get_real_time();
    const long long newest_fill_us = *std::max_element(rig->last_fill_us_.begin(), rig->last_fill_us_.end());
    rig->last_fill_us_[fill->camera] = now_us;
    // The wake-up can precede the multiple by microseconds (the sleep runs on the monotonic clock,
    // the multiple is on the real-time one): a little margin keeps it in its own slot.
    slot = (now_us + std::min(kEarlyWakeUs, period_us / 8)) / period_us;
    if (now_us - newest_fill_us > kSessionGapUs) {  // a new client
      rig->started_ = false;
      rig->seen_.assign(rig->seen_.size(), false);
      rig->last_slot_.assign(rig->last_slot_.size(), 0);
      rig->newest_slot_ = 0;
    }
    // Never back in time: two images in one slot (a fake woken twice within one period) carry
    // the same frame and timestamp, and the client keeps one of them.
    slot = std::max(slot, rig->last_slot_[fill->camera]);
    rig->last_slot_[fill->camera] = slot;
    rig->newest_slot_ = std::max(rig->newest_slot_, slot);
    if (!rig->started_) {
      // Until every fake streams, every image is frame 0. Frame 0 is the newest slot any fake
      // has filled when the last one starts, so no slot is frame 0 on one camera and frame 1 on
      // another.
      rig->seen_[fill->camera] = true;
      bool all = true;
      for (bool s : rig->seen_) all = all && s;
      if (all) {
        rig->started_ = true;
        rig->start_slot_ = rig->newest_slot_;
      }
    } else {
      frame = static_cast<long>(std::max(0LL, slot - rig->start_slot_));
    }
    ++rig->served_[fill->camera];
  }
  arv_buffer_set_timestamp(buffer, static_cast<guint64>(slot * period_us * 1000));
  const std::vector<unsigned char>& bytes = rig->frames_[frame % rig->frames_.size()][fill->camera];
  size_t size = 0;
  void* out = const_cast<void*>(arv_buffer_get_data(buffer, &size));
  const Camera& camera = rig->rig_.cameras[fill->camera];
  if (out == nullptr || static_cast<int>(arv_buffer_get_image_width(buffer)) != camera.width ||
      static_cast<int>(arv_buffer_get_image_height(buffer)) != camera.height) {
    return;  // a client asked for another size: it gets the fake's own content
  }
  // The fake reports a size of 0 (aravis.md); its buffer holds the full payload it computed.
  std::memcpy(out, bytes.data(), bytes.size());
}

FakeRig::FakeRig(const std::string& dataset_dir, const FakeRigOptions& options) {
  DatasetReader reader;
  reader.Open(dataset_dir, FrameSelection::kCommon);
  if (reader.frame_count() == 0) throw Error(dataset_dir + ": the dataset has no frames to serve");
  rig_ = reader.rig();
  const std::vector<int> rgb = rig_.RgbCameraIndices();
  for (int i = 0; i < reader.frame_count(); ++i) {
    const FrameSet f = reader.ReadFrame(i);
    std::vector<std::vector<unsigned char>> row(rig_.cameras.size());
    for (size_t k = 0; k < rgb.size(); ++k) row[rgb[k]] = WireBytes(f.rgb[k], rig_.cameras[rgb[k]], f.index);
    if (rig_.DepthCameraIndex() >= 0) {
      row[rig_.DepthCameraIndex()] = WireBytes(f.depth, rig_.cameras[rig_.DepthCameraIndex()], f.index);
    }
    frames_.push_back(std::move(row));
  }
  StartFakes(options);
}

FakeRig::FakeRig(const Rig& rig, std::vector<std::vector<cv::Mat>> frames, const FakeRigOptions& options)
    : rig_(rig) {
  if (frames.empty()) throw Error("fake rig: no frames to serve");
  for (size_t f = 0; f < frames.size(); ++f) {
    std::vector<std::vector<unsigned char>> row;
    for (size_t c = 0; c < rig_.cameras.size(); ++c) row.push_back(WireBytes(frames[f][c], rig_.cameras[c], static_cast<int>(f)));
    frames_.push_back(std::move(row));
  }
  StartFakes(options);
}

void FakeRig::StartFakes(const FakeRigOptions& o) {
  if (o.network.rfind("127.", 0) != 0) throw Error("fake rig: network '" + o.network + "' is not loopback");
  if (!(o.fps > 0.0 && o.fps <= 1000.0)) throw Error("fake rig: fps must be in (0, 1000]");
  if (o.loss_permille < 0.0 || o.loss_permille > 1000.0) throw Error("fake rig: loss must be 0..1000 per thousand");
  const size_t n = rig_.cameras.size();
  seen_.assign(n, false);
  last_slot_.assign(n, 0);
  last_fill_us_.assign(n, 0);
  served_.assign(n, 0);
  for (size_t c = 0; c < n; ++c) {
    Camera& cam = rig_.cameras[c];
    const std::string address = o.network + std::to_string(o.first_host + static_cast<int>(c));
    const std::string serial = "HT" + std::to_string(c);
    in_addr_t binary = 0;
    if (inet_pton(AF_INET, address.c_str(), &binary) != 1) throw Error("fake rig: '" + address + "' is not an IPv4 address");
    if (address != "127.0.0.1") AddAlias(binary);
    aliases_.push_back(binary);
    ArvGvFakeCamera* gv = arv_gv_fake_camera_new_full(address.c_str(), serial.c_str(), nullptr);
    if (gv == nullptr || !arv_gv_fake_camera_is_running(gv)) {
      if (gv != nullptr) g_object_unref(gv);
      RemoveAlias(binary);
      aliases_.pop_back();
      throw Error("camera '" + cam.name + "': cannot serve a fake on " + address +
                  " (address in use, or not a local address)");
    }
    if (o.loss_permille > 0.0) g_object_set(gv, "gvsp-lost-ratio", o.loss_permille / 1000.0, nullptr);
    auto fill = std::make_unique<Fill>();
    fill->rig = this;
    fill->camera = static_cast<int>(c);
    fill->fake = arv_gv_fake_camera_get_fake_camera(gv);
    // The fake's defaults until a client sets its own: this camera's size and format.
    arv_fake_camera_write_register(fill->fake, ARV_FAKE_CAMERA_REGISTER_WIDTH, cam.width);
    arv_fake_camera_write_register(fill->fake, ARV_FAKE_CAMERA_REGISTER_HEIGHT, cam.height);
    arv_fake_camera_write_register(fill->fake, ARV_FAKE_CAMERA_REGISTER_PIXEL_FORMAT,
                                   cam.kind == CameraKind::kDepth ? ARV_PIXEL_FORMAT_MONO_16 : ARV_PIXEL_FORMAT_RGB_8_PACKED);
    arv_fake_camera_set_fill_pattern(fill->fake, reinterpret_cast<ArvFakeCameraFillPattern>(&FakeRigFill), fill.get());
    fakes_.push_back(gv);
    fills_.push_back(std::move(fill));

    cam.source = address;
    CameraSource& s = cam.source_options;
    s = CameraSource();
    s.lookup = SourceLookup::kAddress;
    s.pixel_format = cam.kind == CameraKind::kDepth ? "Mono16" : "RGB8";
    s.frame_rate = o.fps;
    s.packet_size = o.packet_size;
  }
}

void FakeRig::WithdrawControl(int index) {
  if (index >= 0 && index < static_cast<int>(fills_.size())) {
    arv_fake_camera_set_control_channel_privilege(fills_[index]->fake, 0);
  }
}

void FakeRig::StopCamera(int index) {
  if (index < 0 || index >= static_cast<int>(fakes_.size()) || fakes_[index] == nullptr) return;
  arv_fake_camera_set_fill_pattern(fills_[index]->fake, nullptr, nullptr);
  g_object_unref(fakes_[index]);  // joins the fake's threads
  fakes_[index] = nullptr;
  RemoveAlias(aliases_[index]);
}

std::vector<long> FakeRig::served() const {
  std::lock_guard lock(mutex_);
  return served_;
}

// Cleanup order of aravis.md: the fill pattern is reset before the fake goes, and the fill data
// (fills_, frames_) outlive every fake.
FakeRig::~FakeRig() {
  for (size_t i = 0; i < fakes_.size(); ++i) StopCamera(static_cast<int>(i));
}

}  // namespace handtrack
