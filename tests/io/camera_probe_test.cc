#include "io/camera_probe.h"

#include <arv.h>
#include <gtest/gtest.h>

#include <algorithm>

#include "handtrack/error.h"

namespace handtrack {
namespace {

// Every test here stays on loopback or in-process: GigE Vision discovery is never enabled.

TEST(CameraProbe, ListsTheInProcessFakeCamera) {
  CameraListOptions options;
  options.fake = true;
  const auto cameras = ListCameras(options);
  const bool found = std::any_of(cameras.begin(), cameras.end(),
                                 [](const CameraInfo& c) { return c.protocol == "Fake"; });
  EXPECT_TRUE(found) << cameras.size() << " cameras listed";
  for (const CameraInfo& c : cameras) EXPECT_NE(c.protocol, "GigEVision") << "discovery was not asked for";
}

TEST(CameraProbe, WithoutFakeOrDiscoveryNoNetworkCameraIsListed) {
  const auto cameras = ListCameras(CameraListOptions{});
  for (const CameraInfo& c : cameras) {
    EXPECT_NE(c.protocol, "GigEVision");
    EXPECT_NE(c.protocol, "Fake");
  }
}

TEST(CameraProbe, OpensAGigEVisionFakeByLoopbackAddress) {
  ArvGvFakeCamera* fake = arv_gv_fake_camera_new_full("127.0.0.1", "HTPROBE01", nullptr);
  ASSERT_NE(fake, nullptr);
  ASSERT_TRUE(arv_gv_fake_camera_is_running(fake));
  const CameraInfo info = ProbeCamera("127.0.0.1");
  EXPECT_EQ(info.protocol, "GigEVision");
  EXPECT_EQ(info.serial, "HTPROBE01");
  EXPECT_FALSE(info.model.empty());
  g_object_unref(fake);
}

TEST(CameraProbe, MissingCameraIsOneLineErrorNamingIt) {
  // 127.0.0.2 is loopback with nothing listening.
  try {
    ProbeCamera("127.0.0.2");
    FAIL() << "expected an error";
  } catch (const Error& e) {
    const std::string m = e.what();
    EXPECT_NE(m.find("127.0.0.2"), std::string::npos) << m;
    EXPECT_EQ(m.find('\n'), std::string::npos) << m;
  }
}

}  // namespace
}  // namespace handtrack
