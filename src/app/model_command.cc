// handtrack model --check FILE: validates a hand model and prints its summary.
#include <iomanip>
#include <iostream>

#include "app/commands.h"
#include "model/kinematics.h"
#include "model/model_io.h"

namespace handtrack::app {
namespace {

struct ModelOptions {
  std::string check;
};

int CheckModel(const ModelOptions& o) {
  const HandModel model = LoadHandModel(o.check);
  HandKinematics hand(model);
  hand.Update(RestPose(model, Eigen::Vector3d::Zero()));
  const auto sites = hand.Sites();
  std::cout << o.check << ": valid hand model '" << model.name << "' ("
            << (model.handedness == Handedness::kRight ? "right" : "left") << " hand)\n"
            << "  " << model.bones.size() << " bones, " << kNumParams << " parameters, "
            << model.gaussians.size() << " Gaussians, mesh " << model.mesh.rest_vertices.size()
            << " vertices / " << model.mesh.triangles.size() << " triangles\n"
            << "  sites at the rest pose (hand frame, mm):\n"
            << std::fixed << std::setprecision(1);
  for (int s = 0; s < kNumSites; ++s) {
    std::cout << "    " << std::left << std::setw(12) << kSiteNames[s] << std::right << " ("
              << sites[s].x() << ", " << sites[s].y() << ", " << sites[s].z() << ")\n";
  }
  return 0;
}

}  // namespace

void AddModelCommand(CLI::App& app, Run* run) {
  auto options = std::make_shared<ModelOptions>();
  CLI::App* cmd = app.add_subcommand("model", "Inspect hand model files");
  cmd->add_option("--check", options->check,
                  "Validate MODEL.yaml (bones, joint limits, Gaussians, mesh) and print a summary; "
                  "exit 1 with the file and field on any error")
      ->required()
      ->type_name("MODEL.yaml");
  cmd->callback([run, options] { *run = [options] { return CheckModel(*options); }; });
}

}  // namespace handtrack::app
