#pragma once

#include <CLI/CLI.hpp>
#include <functional>
#include <string>

namespace handtrack::app {

// Each subcommand registers its flags on `app` and sets `run` to what it does once parsed; the
// function returns the process exit status. Errors are thrown as handtrack::Error and printed by
// main as one line.
using Run = std::function<int()>;

void AddDemoCommand(CLI::App& app, Run* run);
void AddDevicesCommand(CLI::App& app, Run* run);
void AddModelCommand(CLI::App& app, Run* run);
void AddSynthCommand(CLI::App& app, Run* run);
void AddEvalCommand(CLI::App& app, Run* run);
void AddViewCommand(CLI::App& app, Run* run);
void AddTrackCommand(CLI::App& app, Run* run);
void AddReportCommand(CLI::App& app, Run* run);
void AddCamerasCommand(CLI::App& app, Run* run);
void AddRecordCommand(CLI::App& app, Run* run);
void AddServeFakeCommand(CLI::App& app, Run* run);
void AddTrainDetectorCommand(CLI::App& app, Run* run);
void AddDetectCommand(CLI::App& app, Run* run);
void AddFitModelCommand(CLI::App& app, Run* run);

}  // namespace handtrack::app
