#pragma once

#include <string>
#include <string_view>

#include "model/hand_model.h"

namespace handtrack {

// Reads and validates a hand model (YAML readable by cv::FileStorage; see config/hand_model.yaml
// for the layout). Throws handtrack::Error with a one-line message naming the file and the field on
// any problem: a missing file, truncated YAML, a missing or unknown bone, a non-positive sigma or
// length, lower > upper limits, a Gaussian on a bone that does not exist, NaN anywhere.
// The mesh is built (BuildHandMesh) before returning.
HandModel LoadHandModel(const std::string& path);

// Same from text already in memory; `source` names it in error messages.
HandModel ParseHandModel(std::string_view yaml, const std::string& source);

// The default right hand (config/hand_model.yaml, embedded at build time).
HandModel DefaultHandModel();

// Writes the model so that LoadHandModel reads it back equal. Writes to a temporary file beside
// `path` and renames it, so an existing file is never left half written. Throws handtrack::Error.
void SaveHandModel(const HandModel& model, const std::string& path);

// The same hand of the other side: the handedness flips, everything else is shared.
HandModel Mirrored(const HandModel& model);

}  // namespace handtrack
