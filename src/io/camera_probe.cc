#include "io/camera_probe.h"

#include <arv.h>

#include "handtrack/error.h"

namespace handtrack {
namespace {

std::string Str(const char* s) { return s == nullptr ? std::string() : std::string(s); }

// Applies the interface choice to Aravis's process-wide interface table.
void SelectInterfaces(const CameraListOptions& options) {
  arv_enable_interface("USB3Vision");
  if (options.gige_discovery) {
    arv_enable_interface("GigEVision");
  } else {
    arv_disable_interface("GigEVision");
  }
  if (options.fake) {
    arv_enable_interface("Fake");
  } else {
    arv_disable_interface("Fake");
  }
}

}  // namespace

std::vector<CameraInfo> ListCameras(const CameraListOptions& options) {
  SelectInterfaces(options);
  arv_update_device_list();
  std::vector<CameraInfo> cameras;
  const unsigned int n = arv_get_n_devices();
  for (unsigned int i = 0; i < n; ++i) {
    CameraInfo c;
    c.id = Str(arv_get_device_id(i));
    c.protocol = Str(arv_get_device_protocol(i));
    c.address = Str(arv_get_device_address(i));
    c.vendor = Str(arv_get_device_vendor(i));
    c.model = Str(arv_get_device_model(i));
    c.serial = Str(arv_get_device_serial_nbr(i));
    cameras.push_back(c);
  }
  return cameras;
}

CameraInfo ProbeCamera(const std::string& address) {
  // Opening by address talks to that address only (../shared/notes/aravis.md).
  arv_enable_interface("GigEVision");
  GError* error = nullptr;
  ArvCamera* camera = arv_camera_new(address.c_str(), &error);
  if (camera == nullptr) {
    const std::string reason = error != nullptr ? error->message : "no answer";
    if (error != nullptr) g_error_free(error);
    throw Error("camera " + address + ": cannot open (" + reason + ")");
  }
  CameraInfo c;
  c.id = address;
  c.address = address;
  c.vendor = Str(arv_camera_get_vendor_name(camera, nullptr));
  c.model = Str(arv_camera_get_model_name(camera, nullptr));
  c.serial = Str(arv_camera_get_device_serial_number(camera, nullptr));
  ArvDevice* device = arv_camera_get_device(camera);
  c.protocol = ARV_IS_GV_DEVICE(device) ? "GigEVision" : (ARV_IS_UV_DEVICE(device) ? "USB3Vision" : "Fake");
  g_object_unref(camera);
  return c;
}

}  // namespace handtrack
