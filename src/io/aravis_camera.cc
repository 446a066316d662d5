#include "io/aravis_camera.h"

#include <arpa/inet.h>
#include <arv.h>
#include <dirent.h>
#include <netinet/in.h>
#include <sys/socket.h>
#include <sys/stat.h>

#include <chrono>
#include <cstring>
#include <opencv2/imgproc.hpp>

#include "handtrack/error.h"

namespace handtrack {
namespace {

constexpr int kStreamBuffers = 8;  // queued per camera: a few frames of slack for the consumer

std::string TakeMessage(GError* error) {
  if (error == nullptr) return "no reason given";
  std::string m = error->message;
  g_error_free(error);
  return m;
}

int64_t SteadyNowNs() {
  return std::chrono::duration_cast<std::chrono::nanoseconds>(
             std::chrono::steady_clock::now().time_since_epoch())
      .count();
}

// Sizes the receive buffer of this process's UDP socket(s) bound to `port` (the stream's).
// Aravis applies "socket-buffer-size" only when a frame starts, so a stream's first image arrives
// in the kernel's default buffer (212 KB here), smaller than one 320x240 RGB8 image: when the
// stream thread is not scheduled during that burst (six cameras start on one multiple of the
// frame period), packets are dropped and the first image times out. Sized before acquisition
// starts, the first image has the room every later one has.
void SizeStreamSocket(guint16 port, int bytes) {
  DIR* dir = opendir("/proc/self/fd");
  if (dir == nullptr) return;  // Aravis still sizes it from the first frame on
  while (const dirent* entry = readdir(dir)) {
    char* end = nullptr;
    const long fd = std::strtol(entry->d_name, &end, 10);
    if (end == entry->d_name || *end != '\0' || fd == dirfd(dir)) continue;
    struct stat st;
    int type = 0;
    socklen_t length = sizeof type;
    sockaddr_in address{};
    socklen_t address_length = sizeof address;
    if (fstat(static_cast<int>(fd), &st) != 0 || !S_ISSOCK(st.st_mode)) continue;
    if (getsockopt(static_cast<int>(fd), SOL_SOCKET, SO_TYPE, &type, &length) != 0 || type != SOCK_DGRAM) continue;
    if (getsockname(static_cast<int>(fd), reinterpret_cast<sockaddr*>(&address), &address_length) != 0 ||
        address.sin_family != AF_INET || ntohs(address.sin_port) != port) {
      continue;
    }
    setsockopt(static_cast<int>(fd), SOL_SOCKET, SO_RCVBUF, &bytes, sizeof bytes);
  }
  closedir(dir);
}

int BytesPerPixel(const std::string& format) {
  if (format == "RGB8" || format == "BGR8") return 3;
  if (format == "Mono16" || format == "Coord3D_C16") return 2;
  return 1;
}

const char* StatusName(ArvBufferStatus status) {
  switch (status) {
    case ARV_BUFFER_STATUS_CLEARED: return "cleared";
    case ARV_BUFFER_STATUS_TIMEOUT: return "timeout";
    case ARV_BUFFER_STATUS_MISSING_PACKETS: return "missing_packets";
    case ARV_BUFFER_STATUS_WRONG_PACKET_ID: return "wrong_packet_id";
    case ARV_BUFFER_STATUS_SIZE_MISMATCH: return "size_mismatch";
    case ARV_BUFFER_STATUS_FILLING: return "filling";
    case ARV_BUFFER_STATUS_ABORTED: return "aborted";
    default: return "unknown";
  }
}

// The GigE Vision bootstrap register GVCP Capability (0x0934) and its PACKETRESEND bit (bit 29,
// counted from the most significant bit as the standard counts).
constexpr guint64 kGvcpCapabilityRegister = 0x0934;
constexpr guint32 kGvcpCapabilityPacketResend = 1u << 2;

bool CanResendPackets(ArvDevice* device) {
  guint32 capability = 0;
  GError* error = nullptr;
  if (!arv_device_read_register(device, kGvcpCapabilityRegister, &capability, &error)) {
    if (error != nullptr) g_error_free(error);
    return false;
  }
  return (capability & kGvcpCapabilityPacketResend) != 0;
}

// A stream's own counters: underruns, and for GigE Vision the packets resent and missing.
CameraCounters StreamTotals(ArvStream* stream) {
  CameraCounters c;
  guint64 completed = 0, failures = 0, underruns = 0;
  arv_stream_get_statistics(stream, &completed, &failures, &underruns);
  c.underruns = underruns;
  if (ARV_IS_GV_STREAM(stream)) {
    guint64 resent = 0, missing = 0;
    arv_gv_stream_get_statistics(ARV_GV_STREAM(stream), &resent, &missing);
    c.resent_packets = resent;
    c.missing_packets = missing;
  }
  return c;
}

}  // namespace

std::string DefaultPixelFormat(CameraKind kind) { return kind == CameraKind::kDepth ? "Mono16" : "RGB8"; }

bool SupportedPixelFormat(CameraKind kind, const std::string& f) {
  if (kind == CameraKind::kDepth) return f == "Mono16" || f == "Coord3D_C16";
  return f == "RGB8" || f == "BGR8" || f == "Mono8";
}

AravisCamera::AravisCamera(const Camera& camera, int rig_index, FrameCallback on_frame)
    : camera_(camera), rig_index_(rig_index), on_frame_(std::move(on_frame)) {
  depth_unit_mm_ = camera.depth_unit_mm;
}

AravisCamera::~AravisCamera() { Close(); }

std::string AravisCamera::Label() const { return "camera '" + camera_.name + "' (" + camera_.source + ")"; }

void AravisCamera::Open() {
  if (camera_.source.empty()) {
    throw Error(Label() + ": the rig gives no source (device_id, serial or address) to open it by");
  }
  pixel_format_ = camera_.source_options.pixel_format.empty() ? DefaultPixelFormat(camera_.kind)
                                                              : camera_.source_options.pixel_format;
  if (!SupportedPixelFormat(camera_.kind, pixel_format_)) {
    throw Error(Label() + ": pixel format '" + pixel_format_ + "' cannot be used for a " +
                (camera_.kind == CameraKind::kDepth ? "depth camera (use Mono16 or Coord3D_C16)"
                                                    : "rgb camera (use RGB8, BGR8 or Mono8)"));
  }
  // An address is opened directly (no discovery broadcast); ids and serials need the device list
  // of the enabled interfaces, which for GigE Vision means a discovery broadcast.
  arv_enable_interface("GigEVision");
  GError* error = nullptr;
  arv_camera_ = arv_camera_new(camera_.source.c_str(), &error);
  if (arv_camera_ == nullptr) {
    throw Error(Label() + ": cannot open the camera (" + TakeMessage(error) +
                "); is it connected and powered, and is the rig's source right?");
  }
  control_lost_ = false;
  g_signal_connect(arv_camera_get_device(arv_camera_), "control-lost", G_CALLBACK(&AravisCamera::OnControlLost), this);
  try {
    Configure();
  } catch (...) {
    Close();
    throw;
  }
}

void AravisCamera::Configure() {
  const CameraSource& s = camera_.source_options;
  GError* error = nullptr;
  arv_camera_set_pixel_format_from_string(arv_camera_, pixel_format_.c_str(), &error);
  if (error != nullptr) {
    throw Error(Label() + ": cannot give pixel format '" + pixel_format_ + "' (" + TakeMessage(error) + ")");
  }
  const char* got = arv_camera_get_pixel_format_as_string(arv_camera_, &error);
  const std::string actual = got != nullptr ? got : TakeMessage(error);
  if (actual != pixel_format_) {
    throw Error(Label() + ": asked for pixel format '" + pixel_format_ + "', the camera gives '" + actual + "'");
  }
  arv_camera_set_region(arv_camera_, s.offset_x, s.offset_y, camera_.width, camera_.height, &error);
  if (error != nullptr) {
    throw Error(Label() + ": cannot set the region " + std::to_string(camera_.width) + "x" +
                std::to_string(camera_.height) + " at (" + std::to_string(s.offset_x) + ", " +
                std::to_string(s.offset_y) + ") (" + TakeMessage(error) + ")");
  }
  gint x = 0, y = 0, w = 0, h = 0;
  arv_camera_get_region(arv_camera_, &x, &y, &w, &h, nullptr);
  if (w != camera_.width || h != camera_.height || x != s.offset_x || y != s.offset_y) {
    throw Error(Label() + ": asked for a " + std::to_string(camera_.width) + "x" + std::to_string(camera_.height) +
                " region, the camera gives " + std::to_string(w) + "x" + std::to_string(h) + " at (" +
                std::to_string(x) + ", " + std::to_string(y) + ")");
  }
  if (s.trigger == TriggerMode::kFreeRun) {
    arv_camera_clear_triggers(arv_camera_, &error);
  } else {
    arv_camera_set_trigger(arv_camera_, s.trigger == TriggerMode::kSoftware ? "Software" : s.trigger_line.c_str(), &error);
  }
  if (error != nullptr) throw Error(Label() + ": cannot set the trigger (" + TakeMessage(error) + ")");
  if (s.frame_rate > 0.0) {
    arv_camera_set_frame_rate(arv_camera_, s.frame_rate, &error);
    if (error != nullptr) {
      throw Error(Label() + ": cannot set the frame rate " + std::to_string(s.frame_rate) + " Hz (" +
                  TakeMessage(error) + ")");
    }
  }
  if (arv_camera_is_gv_device(arv_camera_)) {
    if (s.packet_size > 0) {
      arv_camera_gv_set_packet_size(arv_camera_, s.packet_size, &error);
    } else {
      arv_camera_gv_auto_packet_size(arv_camera_, &error);
    }
    if (error != nullptr) throw Error(Label() + ": cannot set the packet size (" + TakeMessage(error) + ")");
    // The size is settled here, once. Aravis would otherwise check it again when the stream is
    // created (its default, adjust on failure once): on a loaded host that check times out, and the
    // renegotiation's test packets (hundreds, measured) fill the new stream socket just as the
    // camera's first image arrives, which the kernel then drops without a trace.
    arv_camera_gv_set_packet_size_adjustment(arv_camera_, ARV_GV_PACKET_SIZE_ADJUSTMENT_NEVER);
  }
  if (!s.depth_scale_feature.empty()) {
    const double scale = arv_device_get_float_feature_value(arv_camera_get_device(arv_camera_),
                                                            s.depth_scale_feature.c_str(), &error);
    if (error != nullptr || !(scale > 0.0)) {
      throw Error(Label() + ": cannot read the depth scale feature '" + s.depth_scale_feature + "' (" +
                  (error != nullptr ? TakeMessage(error) : "not positive") + ")");
    }
    depth_unit_mm_ = scale;
  }
}

void AravisCamera::Start() {
  GError* error = nullptr;
  stream_ = arv_camera_create_stream(arv_camera_, reinterpret_cast<ArvStreamCallback>(&AravisCamera::OnStreamEvent), this, &error);
  if (stream_ == nullptr) throw Error(Label() + ": cannot open the stream (" + TakeMessage(error) + ")");
  const CameraSource& s = camera_.source_options;
  if (ARV_IS_GV_STREAM(stream_)) {
    // A fixed receive buffer: ../shared/notes/aravis.md.
    if (s.socket_buffer_bytes > 0) {
      g_object_set(stream_, "socket-buffer", ARV_GV_STREAM_SOCKET_BUFFER_FIXED, "socket-buffer-size",
                   s.socket_buffer_bytes, nullptr);
    }
    packet_resend_ = s.packet_resend == PacketResend::kAlways ||
                     (s.packet_resend == PacketResend::kAuto && CanResendPackets(arv_camera_get_device(arv_camera_)));
    g_object_set(stream_, "packet-resend",
                 packet_resend_ ? ARV_GV_STREAM_PACKET_RESEND_ALWAYS : ARV_GV_STREAM_PACKET_RESEND_NEVER, nullptr);
    if (s.socket_buffer_bytes > 0) SizeStreamSocket(arv_gv_stream_get_port(ARV_GV_STREAM(stream_)), s.socket_buffer_bytes);
  }
  const guint payload = arv_camera_get_payload(arv_camera_, &error);
  if (error != nullptr) throw Error(Label() + ": cannot read the payload size (" + TakeMessage(error) + ")");
  for (int i = 0; i < kStreamBuffers; ++i) arv_stream_push_buffer(stream_, arv_buffer_new(payload, nullptr));
  {
    std::lock_guard lock(counters_mutex_);
    stats_stream_ = stream_;
  }
  last_frame_ns_ = SteadyNowNs();
  arv_camera_start_acquisition(arv_camera_, &error);
  if (error != nullptr) throw Error(Label() + ": cannot start acquisition (" + TakeMessage(error) + ")");
}

void AravisCamera::SoftwareTrigger() {
  if (arv_camera_ != nullptr) arv_camera_software_trigger(arv_camera_, nullptr);
}

void AravisCamera::Close() {
  if (arv_camera_ != nullptr && stream_ != nullptr && !control_lost_) {
    arv_camera_stop_acquisition(arv_camera_, nullptr);
  }
  if (stream_ != nullptr) {
    {
      std::lock_guard lock(counters_mutex_);
      const CameraCounters totals = StreamTotals(stream_);
      underruns_closed_ += totals.underruns;
      resent_closed_ += totals.resent_packets;
      missing_closed_ += totals.missing_packets;
      stats_stream_ = nullptr;
    }
    g_object_unref(stream_);  // joins the stream thread
    stream_ = nullptr;
  }
  if (arv_camera_ != nullptr) {
    g_signal_handlers_disconnect_by_data(arv_camera_get_device(arv_camera_), this);
    g_object_unref(arv_camera_);
    arv_camera_ = nullptr;
  }
}

void AravisCamera::OnStreamEvent(void* self, int type, ArvBuffer* buffer) {
  if (type == ARV_STREAM_CALLBACK_TYPE_BUFFER_DONE) static_cast<AravisCamera*>(self)->HandleBuffer(buffer);
}

void AravisCamera::OnControlLost(void* /*device*/, void* self) {
  static_cast<AravisCamera*>(self)->control_lost_ = true;  // the monitor reacts, not this thread
}

// Runs in the stream thread: pop, check, copy, push back. Incomplete buffers are counted and
// never passed on as images.
void AravisCamera::HandleBuffer(ArvBuffer* /*done*/) {
  ArvBuffer* buffer = arv_stream_try_pop_buffer(stream_);
  if (buffer == nullptr) return;
  const ArvBufferStatus status = arv_buffer_get_status(buffer);
  if (status != ARV_BUFFER_STATUS_SUCCESS) {
    std::lock_guard lock(counters_mutex_);
    ++counters_.failed;
    ++counters_.failed_by_status[StatusName(status)];
    arv_stream_push_buffer(stream_, buffer);
    return;
  }
  const ArvBufferPayloadType payload = arv_buffer_get_payload_type(buffer);
  if (payload != ARV_BUFFER_PAYLOAD_TYPE_IMAGE && payload != ARV_BUFFER_PAYLOAD_TYPE_EXTENDED_CHUNK_DATA) {
    // Complete but no image (seen once at a GigE Vision fake's stream start): asking it for a
    // width would only raise Aravis's assertion. Counted, never passed on.
    std::lock_guard lock(counters_mutex_);
    ++counters_.failed;
    ++counters_.failed_by_status["not_an_image"];
    arv_stream_push_buffer(stream_, buffer);
    return;
  }
  const int w = arv_buffer_get_image_width(buffer), h = arv_buffer_get_image_height(buffer);
  size_t size = 0;
  const void* data = arv_buffer_get_image_data(buffer, &size);
  const size_t expected = static_cast<size_t>(w) * h * BytesPerPixel(pixel_format_);
  if (w != camera_.width || h != camera_.height || data == nullptr || (size != 0 && size < expected)) {
    std::lock_guard lock(counters_mutex_);
    ++counters_.failed;
    ++counters_.failed_by_status["size_mismatch"];
    arv_stream_push_buffer(stream_, buffer);
    return;
  }
  CapturedFrame f;
  f.camera = rig_index_;
  f.device_timestamp_ns = static_cast<int64_t>(arv_buffer_get_timestamp(buffer));
  f.host_timestamp_ns = SteadyNowNs();
  f.frame_id = arv_buffer_get_frame_id(buffer);
  if (camera_.kind == CameraKind::kDepth) {
    f.image = cv::Mat(h, w, CV_16UC1, const_cast<void*>(data)).clone();
  } else if (pixel_format_ == "RGB8") {
    cv::cvtColor(cv::Mat(h, w, CV_8UC3, const_cast<void*>(data)), f.image, cv::COLOR_RGB2BGR);
  } else if (pixel_format_ == "BGR8") {
    f.image = cv::Mat(h, w, CV_8UC3, const_cast<void*>(data)).clone();
  } else {
    cv::cvtColor(cv::Mat(h, w, CV_8UC1, const_cast<void*>(data)), f.image, cv::COLOR_GRAY2BGR);
  }
  arv_stream_push_buffer(stream_, buffer);
  last_frame_ns_ = f.host_timestamp_ns;
  {
    std::lock_guard lock(counters_mutex_);
    ++counters_.frames;
  }
  on_frame_(std::move(f));
}

CameraCounters AravisCamera::counters() const {
  std::lock_guard lock(counters_mutex_);
  CameraCounters c = counters_;
  const CameraCounters open = stats_stream_ != nullptr ? StreamTotals(stats_stream_) : CameraCounters();
  c.underruns = underruns_closed_ + open.underruns;
  c.resent_packets = resent_closed_ + open.resent_packets;
  c.missing_packets = missing_closed_ + open.missing_packets;
  return c;
}

std::string AravisCamera::StreamStatistics() const {
  std::lock_guard lock(counters_mutex_);
  if (stats_stream_ == nullptr) return "no stream";
  guint64 completed = 0, failures = 0, underruns = 0;
  arv_stream_get_statistics(stats_stream_, &completed, &failures, &underruns);
  return "completed " + std::to_string(completed) + ", failures " + std::to_string(failures) +
         ", underruns " + std::to_string(underruns);
}

}  // namespace handtrack
