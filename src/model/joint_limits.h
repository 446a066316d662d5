#pragma once

#include "handtrack/pose.h"
#include "model/hand_model.h"

namespace handtrack {

// Joint-limit penalty of Stoll et al. (ICCV 2011, Eq. 6):
//   E_lim(Θ) = Σ_k  (l_k - θ_k)²  if θ_k < l_k,   (θ_k - h_k)²  if θ_k > h_k,   0 otherwise,
// over every parameter with finite limits. Writes ∂E_lim/∂Θ into `gradient` when it is non-null.
double JointLimitEnergy(const HandModel& model, const Pose& pose, Pose* gradient = nullptr);

// Θ with every parameter moved into [lower, upper].
Pose ClampToLimits(const HandModel& model, const Pose& pose);

// True when every parameter lies within its limits (inclusive).
bool WithinLimits(const HandModel& model, const Pose& pose);

}  // namespace handtrack
