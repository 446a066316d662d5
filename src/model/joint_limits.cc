#include "model/joint_limits.h"

#include <algorithm>

namespace handtrack {

// Stoll et al. 2011, Eq. 6. An infinite bound is never violated, so unbounded parameters (the
// global translation and rotation of the default model) add nothing.
double JointLimitEnergy(const HandModel& model, const Pose& pose, Pose* gradient) {
  double energy = 0.0;
  if (gradient != nullptr) gradient->setZero();
  for (int k = 0; k < kNumParams; ++k) {
    const ParamLimit& limit = model.limits[k];
    double violation = 0.0;  // signed: negative below the lower bound, positive above the upper
    if (pose[k] < limit.lower) violation = pose[k] - limit.lower;
    if (pose[k] > limit.upper) violation = pose[k] - limit.upper;
    energy += violation * violation;
    if (gradient != nullptr) (*gradient)[k] = 2.0 * violation;
  }
  return energy;
}

Pose ClampToLimits(const HandModel& model, const Pose& pose) {
  Pose out = pose;
  for (int k = 0; k < kNumParams; ++k) {
    out[k] = std::clamp(pose[k], model.limits[k].lower, model.limits[k].upper);
  }
  return out;
}

bool WithinLimits(const HandModel& model, const Pose& pose) {
  for (int k = 0; k < kNumParams; ++k) {
    if (!(pose[k] >= model.limits[k].lower && pose[k] <= model.limits[k].upper)) return false;
  }
  return true;
}

}  // namespace handtrack
