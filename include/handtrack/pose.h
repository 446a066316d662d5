#pragma once

#include <Eigen/Core>
#include <array>
#include <string_view>

namespace handtrack {

// The 26 parameters Θ of the hand (paper Section 3): 3 global translation (mm, world frame),
// 3 global rotation (radians; R = Rz(rz) Ry(ry) Rx(rx)), then four angles per finger (radians):
// base flexion, base abduction, middle-joint flexion, distal-joint flexion. For the thumb the base is
// the carpometacarpal saddle joint (flexion + abduction), then MCP and IP flexion.
inline constexpr int kNumParams = 26;
inline constexpr int kNumGlobalParams = 6;
inline constexpr int kNumFingers = 5;
inline constexpr int kParamsPerFinger = 4;

using Pose = Eigen::Matrix<double, kNumParams, 1>;

enum Param : int {
  kTx = 0, kTy, kTz, kRx, kRy, kRz,
  kThumbCmcFlex, kThumbCmcAbd, kThumbMcpFlex, kThumbIpFlex,
  kIndexMcpFlex, kIndexMcpAbd, kIndexPipFlex, kIndexDipFlex,
  kMiddleMcpFlex, kMiddleMcpAbd, kMiddlePipFlex, kMiddleDipFlex,
  kRingMcpFlex, kRingMcpAbd, kRingPipFlex, kRingDipFlex,
  kLittleMcpFlex, kLittleMcpAbd, kLittlePipFlex, kLittleDipFlex,
};

enum class Finger : int { kThumb = 0, kIndex, kMiddle, kRing, kLittle };

// First parameter of finger f; its four angles are FingerParam(f) + 0..3.
constexpr int FingerParam(Finger f) { return kNumGlobalParams + kParamsPerFinger * static_cast<int>(f); }

// Named points the trackers are scored on, in the Dexter 1 order (docs/design.md, Pos3D.txt).
enum Site : int { kThumbTip = 0, kIndexTip, kMiddleTip, kRingTip, kLittleTip, kPalmCentre };
inline constexpr int kNumSites = 6;

// Stable names used in files (pose.csv, poses CSV headers, hand_model.yaml joint limits).
inline constexpr std::array<std::string_view, kNumParams> kParamNames = {
    "tx", "ty", "tz", "rx", "ry", "rz",
    "thumb_cmc_flex", "thumb_cmc_abd", "thumb_mcp_flex", "thumb_ip_flex",
    "index_mcp_flex", "index_mcp_abd", "index_pip_flex", "index_dip_flex",
    "middle_mcp_flex", "middle_mcp_abd", "middle_pip_flex", "middle_dip_flex",
    "ring_mcp_flex", "ring_mcp_abd", "ring_pip_flex", "ring_dip_flex",
    "little_mcp_flex", "little_mcp_abd", "little_pip_flex", "little_dip_flex",
};
inline constexpr std::array<std::string_view, kNumFingers> kFingerNames = {
    "thumb", "index", "middle", "ring", "little"};
inline constexpr std::array<std::string_view, kNumSites> kSiteNames = {
    "thumb_tip", "index_tip", "middle_tip", "ring_tip", "little_tip", "palm_centre"};

}  // namespace handtrack
