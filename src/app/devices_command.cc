// handtrack devices: the Vulkan devices and the cameras this machine can use.
#include <iostream>

#include "app/commands.h"
#include "gpu/context.h"
#include "handtrack/error.h"
#include "io/camera_probe.h"

namespace handtrack::app {
namespace {

struct DevicesOptions {
  bool discover = false;
  bool fake = false;
  std::vector<std::string> addresses;
  std::string device;
};

void PrintVulkanDevices(const DevicesOptions& o) {
  gpu::ContextOptions ctx_options = gpu::ContextOptions::FromEnvironment();
  if (!o.device.empty()) ctx_options.device = o.device;
  ctx_options.log_device = false;
  std::vector<gpu::DeviceInfo> devices;
  try {
    devices = gpu::ListDevices(ctx_options);
  } catch (const Error& e) {
    std::cout << "Vulkan devices: none (" << e.what() << ")\n";
    return;
  }
  // Which one a Context would pick: the same rule as --device / HANDTRACK_VULKAN_DEVICE.
  int chosen = -1;
  try {
    chosen = static_cast<int>(gpu::Context(ctx_options).info().index);
  } catch (const Error& e) {
    if (!o.device.empty()) throw;  // the user named a device that does not exist
    std::cout << "Vulkan: cannot open a device (" << e.what() << ")\n";
  }
  std::cout << "Vulkan devices:\n";
  for (const auto& d : devices) {
    std::cout << "  " << d.index << ": " << d.name << " (" << d.type << ", Vulkan " << d.api_version
              << ")" << (static_cast<int>(d.index) == chosen ? "  <- selected" : "") << "\n";
  }
}

void PrintCameras(const DevicesOptions& o) {
  CameraListOptions list;
  list.gige_discovery = o.discover;
  list.fake = o.fake;
  const auto cameras = ListCameras(list);
  std::cout << "Cameras (USB3 Vision" << (o.discover ? ", GigE Vision discovery" : "")
            << (o.fake ? ", Aravis fake" : "") << "):";
  if (cameras.empty()) std::cout << " none";
  std::cout << "\n";
  for (const auto& c : cameras) {
    std::cout << "  " << c.id << " [" << c.protocol << "] " << c.vendor << " " << c.model
              << " serial " << c.serial << (c.address.empty() ? "" : " at " + c.address) << "\n";
  }
  if (!o.discover) std::cout << "  (GigE Vision cameras: not searched; use --discover or --camera ADDRESS)\n";
  for (const auto& address : o.addresses) {
    const CameraInfo c = ProbeCamera(address);
    std::cout << "  " << address << " [" << c.protocol << "] " << c.vendor << " " << c.model
              << " serial " << c.serial << "\n";
  }
}

int ListAll(const DevicesOptions& o) {
  PrintVulkanDevices(o);
  PrintCameras(o);
  return 0;
}

}  // namespace

void AddDevicesCommand(CLI::App& app, Run* run) {
  auto options = std::make_shared<DevicesOptions>();
  CLI::App* cmd = app.add_subcommand(
      "devices", "List Vulkan devices and cameras. GigE Vision cameras are opened by address only "
                 "(--camera); nothing is broadcast on the network unless --discover is given");
  cmd->add_option("--device", options->device,
                  "Mark this Vulkan device (index or part of its name) as the selected one; "
                  "an error if it does not exist (default: $HANDTRACK_VULKAN_DEVICE, else the "
                  "first hardware GPU, else lavapipe)");
  cmd->add_flag("--discover", options->discover,
                "Broadcast GigE Vision discovery on every network interface");
  cmd->add_option("--camera", options->addresses,
                  "Open the GigE Vision camera at this IP address (or Aravis id) without discovery; "
                  "repeatable")
      ->type_name("ADDRESS");
  cmd->add_flag("--fake", options->fake, "Also list Aravis's in-process fake camera");
  cmd->callback([run, options] { *run = [options] { return ListAll(*options); }; });
}

}  // namespace handtrack::app
