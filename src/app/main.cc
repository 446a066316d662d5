// handtrack: markerless articulated hand tracking from several RGB cameras and one depth camera,
// after Sridhar, Oulasvirta and Theobalt, ICCV 2013. The subcommands are the contract of
// docs/design.md ("Command line"); each exits 0 on success and non-zero with one line on stderr.
#include <CLI/CLI.hpp>
#include <algorithm>
#include <csignal>
#include <iostream>
#include <string>
#include <vector>
#include <opencv2/core.hpp>

#include "app/commands.h"
#include "handtrack/error.h"

int main(int argc, char** argv) {
  // A write past the file size limit (ulimit -f) raises SIGXFSZ, which by default kills the
  // process mid-write and leaves temporary or truncated files behind. Ignored, the write fails
  // with EFBIG instead, and the writers report it and clean up like a full disk.
  std::signal(SIGXFSZ, SIG_IGN);
  CLI::App app{"handtrack: real-time markerless hand tracking from RGB and depth cameras "
               "(Sridhar et al., ICCV 2013)",
               "handtrack"};
  app.set_version_flag("--version", "handtrack 0.1.0");
  app.require_subcommand(1);
  handtrack::app::Run run;
  handtrack::app::AddDemoCommand(app, &run);
  handtrack::app::AddDevicesCommand(app, &run);
  handtrack::app::AddModelCommand(app, &run);
  handtrack::app::AddSynthCommand(app, &run);
  handtrack::app::AddEvalCommand(app, &run);
  handtrack::app::AddViewCommand(app, &run);
  handtrack::app::AddTrackCommand(app, &run);
  handtrack::app::AddReportCommand(app, &run);
  handtrack::app::AddCamerasCommand(app, &run);
  handtrack::app::AddRecordCommand(app, &run);
  handtrack::app::AddServeFakeCommand(app, &run);
  handtrack::app::AddTrainDetectorCommand(app, &run);
  handtrack::app::AddDetectCommand(app, &run);
  handtrack::app::AddFitModelCommand(app, &run);
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    // --help and --version end the parse too, with status 0: CLI11 prints them.
    if (e.get_exit_code() == static_cast<int>(CLI::ExitCodes::Success)) return app.exit(e);
    // A bad command line is bad input like any other: one line and status 1.
    std::string message = e.what();
    std::replace(message.begin(), message.end(), '\n', ' ');
    while (!message.empty() && message.back() == ' ') message.pop_back();
    const std::vector<CLI::App*> parsed = app.get_subcommands();
    const std::string help = parsed.empty() ? "handtrack --help" : "handtrack " + parsed.front()->get_name() + " --help";
    std::cerr << "handtrack: error: " << message << " (see '" << help << "')\n";
    return 1;
  }
  try {
    return run();
  } catch (const handtrack::Error& e) {
    std::cerr << "handtrack: error: " << e.what() << "\n";
    return 1;
  } catch (const cv::Exception& e) {
    std::cerr << "handtrack: error: OpenCV: " << e.err << "\n";
    return 2;
  } catch (const std::exception& e) {
    std::cerr << "handtrack: internal error: " << e.what() << "\n";
    return 3;
  }
}
