// serve-fake, record and cameras as a user meets them, over real GigE Vision packets on
// loopback (127.0.0.x only; cameras opened by address, nothing broadcast).
#include <gtest/gtest.h>

#include <signal.h>
#include <spawn.h>
#include <sys/wait.h>

#include <chrono>
#include <filesystem>
#include <functional>
#include <sstream>
#include <opencv2/core.hpp>
#include <thread>

#include "app/cli_util.h"
#include "handtrack/error.h"
#include "io/poses_csv.h"
#include <nlohmann/json.hpp>
#include "io/dataset.h"
#include "rig/rig.h"

extern char** environ;

namespace handtrack {
namespace {

namespace fs = std::filesystem;
using testing::OneLine;
using testing::RunHandtrack;
using testing::TempDir;

// A shell command in the background until Stop (SIGTERM).
class Background {
 public:
  Background(const std::string& command, const fs::path& log) {
    const std::string cmd = "exec " + command + " >" + log.string() + " 2>&1";
    const char* argv[] = {"sh", "-c", cmd.c_str(), nullptr};
    if (posix_spawn(&pid_, "/bin/sh", nullptr, nullptr, const_cast<char**>(argv), environ) != 0) pid_ = -1;
  }
  ~Background() { Stop(); }
  // Waits until `file` exists (the fakes are listening) or the server died.
  bool WaitFor(const fs::path& file, double seconds) {
    const auto end = std::chrono::steady_clock::now() + std::chrono::duration<double>(seconds);
    while (std::chrono::steady_clock::now() < end) {
      if (fs::exists(file)) return true;
      int status = 0;
      if (pid_ > 0 && waitpid(pid_, &status, WNOHANG) == pid_) {
        pid_ = -1;
        return false;
      }
      std::this_thread::sleep_for(std::chrono::milliseconds(20));
    }
    return false;
  }
  // Sends `signal` to the command (sh execs it, so this is its pid).
  void Signal(int signal) {
    if (pid_ > 0) kill(pid_, signal);
  }
  // Waits up to `seconds` for the command to end: its exit status (128 + signal when killed), or
  // -2 when it is still running.
  int WaitExit(double seconds) {
    const auto end = std::chrono::steady_clock::now() + std::chrono::duration<double>(seconds);
    while (pid_ > 0) {
      int status = 0;
      if (waitpid(pid_, &status, WNOHANG) == pid_) {
        pid_ = -1;
        return WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
      }
      if (std::chrono::steady_clock::now() > end) return -2;
      std::this_thread::sleep_for(std::chrono::milliseconds(10));
    }
    return -1;
  }
  // SIGTERM, then the exit status (-1: not running).
  int Stop() {
    if (pid_ <= 0) return -1;
    kill(pid_, SIGTERM);
    int status = 0;
    waitpid(pid_, &status, 0);
    pid_ = -1;
    return WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
  }

 private:
  pid_t pid_ = -1;
};

// `handtrack ARGS` in the background, its stdout and stderr in `log`.
class Handtrack : public Background {
 public:
  Handtrack(const std::string& args, const fs::path& log) : Background(HANDTRACK_BINARY " " + args, log) {}
};

// `handtrack serve-fake ARGS` in the background.
class ServeFake : public Background {
 public:
  ServeFake(const std::string& args, const fs::path& log) : Background(HANDTRACK_BINARY " serve-fake " + args, log) {}
};

// The mean distance between the sites of two poses files' first `frames` rows.
double MeanSiteDifferenceMm(const fs::path& a_csv, const fs::path& b_csv, int frames) {
  const std::vector<PoseRecord> a = ReadPosesCsv(a_csv.string());
  const std::vector<PoseRecord> b = ReadPosesCsv(b_csv.string());
  EXPECT_EQ(a.size(), static_cast<size_t>(frames));
  EXPECT_EQ(b.size(), static_cast<size_t>(frames));
  double sum = 0;
  int n = 0;
  for (size_t i = 0; i < std::min(a.size(), b.size()); ++i) {
    EXPECT_EQ(a[i].frame, b[i].frame);
    EXPECT_EQ(a[i].winner, b[i].winner) << "frame " << a[i].frame;
    for (int s = 0; s < kNumSites; ++s) {
      sum += (a[i].sites.position[s] - b[i].sites.position[s]).norm();
      ++n;
    }
  }
  return n > 0 ? sum / n : 1e9;
}

// The images a live run's --stats say were lost: failed, from a lost camera, or a time slot some
// cameras missed. Any of them shifts or skips a set, so the run no longer sees the fakes' frames
// 0, 1, 2, ... in order.
int LostImages(const nlohmann::json& stats) {
  int lost = stats["sets_incomplete"].get<int>();
  for (const auto& [name, c] : stats["cameras"].items()) lost += c["failed"].get<int>() + c["lost"].get<int>();
  return lost;
}

// What a recording's --stats say was lost: the live run's losses, and the sets that the capture
// queue or the writer refused and the cameras' underruns, which `record` also warns about.
int RecordingLosses(const nlohmann::json& stats) {
  int lost = LostImages(stats) + stats["sets_overflow"].get<int>() + stats["sets_refused_by_writer"].get<int>();
  for (const auto& [name, c] : stats["cameras"].items()) lost += c["underruns"].get<int>();
  return lost;
}

// Runs `handtrack COMMAND --rig RIG ARGS --stats STATS` (`track --live`, `record`) against a
// fresh serve-fake session until one run loses nothing by `lost_in` (at most three runs): on a
// loaded 2-core machine a fake's image occasionally fails at the client, and the run then skips
// a set, so its frames are no longer the fakes' frames 0, 1, 2, ... in order. A lost image must
// be counted in the stats (checked by LiveTrackingGoesOnUnderOnePercentPacketLoss and by
// `on_loss`, which sees every run that lost some); a run that lost none is compared.
struct LiveSession {
  testing::CliResult result;
  nlohmann::json stats;
};
LiveSession RunServedUntilNothingLost(const std::string& serve_args, const std::string& command,
                                      const std::string& args, const fs::path& rig, const fs::path& stats_json,
                                      const fs::path& log, int (*lost_in)(const nlohmann::json&) = LostImages,
                                      const std::function<void(const LiveSession&)>& on_loss = {}) {
  LiveSession session;
  for (int attempt = 1; attempt <= 3; ++attempt) {
    fs::remove(rig);
    ServeFake server(serve_args + " --rig-out " + rig.string(), log);
    if (!server.WaitFor(rig, 20.0)) {
      ADD_FAILURE() << "serve-fake did not start: " << testing::Slurp(log);
      return session;
    }
    session.result = RunHandtrack(command + " --rig " + rig.string() + args + " --stats " + stats_json.string());
    EXPECT_EQ(server.Stop(), 0) << "serve-fake must shut down cleanly on SIGTERM: " << testing::Slurp(log);
    if (session.result.status != 0) return session;
    session.stats = nlohmann::json::parse(testing::Slurp(stats_json));
    const int lost = lost_in(session.stats);
    if (lost == 0) return session;
    if (on_loss) on_loss(session);
    std::cout << command << " run " << attempt << " lost " << lost << " images or sets; running it again:\n"
              << session.result.out;
  }
  ADD_FAILURE() << "three " << command << " runs in a row lost images";
  return session;
}

bool Same(const cv::Mat& a, const cv::Mat& b) {
  return a.size() == b.size() && a.type() == b.type() && cv::norm(a, b, cv::NORM_INF) == 0;
}

TEST(LiveCli, ServeFakeThenRecordGivesTheSourceImageForImageByteForByte) {
  const fs::path dir = TempDir("live_record");
  const fs::path source = dir / "source", rig = dir / "rig.yaml", rec = dir / "rec";
  const auto synth = RunHandtrack("synth --motion fingerwave --frames 20 --seed 1 --out " + source.string());
  ASSERT_EQ(synth.status, 0) << synth.err;
  // A recording that lost an image skips a set (RunServedUntilNothingLost); it must have warned.
  const LiveSession session = RunServedUntilNothingLost(
      "--from " + source.string() + " --fps 5 --first-host 70", "record",
      " --out " + rec.string() + " --force --frames 20 --sync-clock device", rig, dir / "stats.json",
      dir / "serve.log", RecordingLosses, [](const LiveSession& lossy) {
        EXPECT_NE(lossy.result.err.find("warning"), std::string::npos)
            << "a loss but no warning: " << lossy.result.out << lossy.result.err;
      });
  const testing::CliResult& r = session.result;
  ASSERT_EQ(r.status, 0) << r.err;
  ASSERT_EQ(RecordingLosses(session.stats), 0);
  EXPECT_EQ(r.err.find("warning"), std::string::npos) << "a warning without a loss counted: " << r.out << r.err;
  const Rig served = LoadRig(rig.string());
  ASSERT_EQ(served.cameras.size(), 6u);
  EXPECT_EQ(served.cameras[0].source, "127.0.0.70");
  EXPECT_EQ(served.cameras[0].source_options.lookup, SourceLookup::kAddress);

  DatasetReader a, b;
  a.Open(source.string());
  b.Open(rec.string());
  ASSERT_EQ(b.frame_count(), 20) << r.out;
  ASSERT_EQ(b.rig().cameras.size(), a.rig().cameras.size());
  // The recording starts with the first complete set, the fakes' frame 0, and goes on frame
  // after frame.
  for (int i = 0; i < 20; ++i) {
    const FrameSet fa = a.ReadFrame(i), fb = b.ReadFrame(i);
    for (size_t k = 0; k < fa.rgb.size(); ++k) {
      EXPECT_TRUE(Same(fa.rgb[k], fb.rgb[k])) << "frame " << i << " rgb camera " << k << "\n" << r.out;
    }
    EXPECT_TRUE(Same(fa.depth, fb.depth)) << "frame " << i << " depth\n" << r.out;
  }
  // The recording's calibration is the source's.
  for (size_t c = 0; c < a.rig().cameras.size(); ++c) {
    EXPECT_EQ(a.rig().cameras[c].name, b.rig().cameras[c].name);
    EXPECT_LE((a.rig().cameras[c].K - b.rig().cameras[c].K).cwiseAbs().maxCoeff(), 1e-9);
  }

  // The fakes are gone now: the first camera is reported missing, by name, in one line.
  const auto absent = RunHandtrack("record --rig " + rig.string() + " --out " + (dir / "rec2").string() + " --frames 2");
  EXPECT_EQ(absent.status, 1);
  EXPECT_TRUE(OneLine(absent.err)) << absent.err;
  EXPECT_NE(absent.err.find("camera 'rgb0' (127.0.0.70)"), std::string::npos) << absent.err;
}

TEST(LiveCli, ServeFakeRefusesANonDataset) {
  const fs::path dir = TempDir("live_bad");
  const auto r = RunHandtrack("serve-fake --from " + (dir / "nothing").string() + " --rig-out " + (dir / "r.yaml").string());
  EXPECT_EQ(r.status, 1);
  EXPECT_TRUE(OneLine(r.err)) << r.err;
  EXPECT_FALSE(fs::exists(dir / "r.yaml"));
}

// A wait that cannot end (zero or negative seconds) is refused before any camera is opened.
TEST(LiveCli, NonPositiveTimeoutsAreOneLineErrors) {
  const fs::path dir = TempDir("live_timeouts");
  Rig rig = DefaultRig();
  SaveRig(rig, (dir / "rig.yaml").string());
  for (const std::string value : {"-1", "0"}) {
    const auto live = RunHandtrack("track --live --rig " + (dir / "rig.yaml").string() + " --out " +
                                   (dir / "p.csv").string() + " --live-timeout " + value);
    EXPECT_EQ(live.status, 1) << live.err;
    EXPECT_TRUE(OneLine(live.err)) << live.err;
    EXPECT_NE(live.err.find("--live-timeout: must be positive"), std::string::npos) << live.err;
    const auto record = RunHandtrack("record --rig " + (dir / "rig.yaml").string() + " --out " +
                                     (dir / "rec").string() + " --timeout " + value);
    EXPECT_EQ(record.status, 1) << record.err;
    EXPECT_TRUE(OneLine(record.err)) << record.err;
    EXPECT_NE(record.err.find("--timeout: must be positive"), std::string::npos) << record.err;
    EXPECT_FALSE(fs::exists(dir / "rec"));
    EXPECT_FALSE(fs::exists(dir / "p.csv"));
  }
}

TEST(LiveCli, CamerasChecksARigWithoutBroadcasting) {
  const fs::path dir = TempDir("live_cameras");
  Rig rig = DefaultRig();
  for (size_t i = 0; i < rig.cameras.size(); ++i) {
    rig.cameras[i].source = "127.0.0." + std::to_string(90 + i);  // nothing listens there
    rig.cameras[i].source_options.lookup = SourceLookup::kAddress;
  }
  rig.cameras.resize(1);
  SaveRig(rig, (dir / "rig.yaml").string());
  const auto r = RunHandtrack("cameras --rig " + (dir / "rig.yaml").string());
  EXPECT_EQ(r.status, 1);
  EXPECT_NE(r.out.find("rgb0: MISSING"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("not searched"), std::string::npos) << r.out;
  EXPECT_TRUE(OneLine(r.err)) << r.err;
}

// Live tracking of the fakes serving a synthetic sequence gives the offline poses: the same
// frames through the same MethodTracker. The rate is low enough for a loaded 2-core
// machine to track every set (the test checks that no set was skipped for a newer one).
TEST(LiveCli, LiveTrackingOfServedFramesEqualsOfflineTracking) {
  constexpr int kFrames = 10;
  const fs::path dir = TempDir("live_track");
  const fs::path source = dir / "source", rig = dir / "rig.yaml";
  const auto synth = RunHandtrack("synth --motion fingerwave --frames 20 --seed 1 --out " + source.string());
  ASSERT_EQ(synth.status, 0) << synth.err;
  const std::string tracker = " --method sog --backend cpu --model " + (source / "hand_model.yaml").string() +
                              " --frames " + std::to_string(kFrames);
  const auto offline = RunHandtrack("track " + source.string() + " --out " + (dir / "offline.csv").string() + tracker);
  ASSERT_EQ(offline.status, 0) << offline.err;

  const LiveSession live = RunServedUntilNothingLost(
      "--from " + source.string() + " --fps 3 --first-host 80", "track --live",
      " --out " + (dir / "live.csv").string() + tracker + " --init-pose " +
          (source / "annotations" / "pose.csv").string() + " --backgrounds " + source.string() + " --sync-clock device",
      rig, dir / "live.json", dir / "serve.log");
  ASSERT_EQ(live.result.status, 0) << live.result.err;
  ASSERT_EQ(LostImages(live.stats), 0);
  std::cout << live.result.out;
  const nlohmann::json& stats = live.stats;
  ASSERT_EQ(stats["sets_superseded"].get<int>(), 0) << "the tracker fell behind and skipped frames: " << live.result.out;
  EXPECT_GT(stats["fps"].get<double>(), 0.0);
  EXPECT_GT(stats["latency_ms"]["mean"].get<double>(), 0.0);

  const double mean_mm = MeanSiteDifferenceMm(dir / "offline.csv", dir / "live.csv", kFrames);
  std::cout << "live vs offline: mean site difference " << mean_mm << " mm over " << kFrames << " frames\n";
  EXPECT_LE(mean_mm, 0.5);
}

// The default method live: the hybrid tracker, its first pose from depth (no --init-pose), gives
// what offline `track --init rest` gives, frame for frame and winner for winner.
TEST(LiveCli, LiveHybridTrackingFromDepthEqualsOfflineTracking) {
  constexpr int kFrames = 8;
  const fs::path dir = TempDir("live_hybrid");
  const fs::path source = dir / "source", rig = dir / "rig.yaml";
  const auto synth = RunHandtrack("synth --motion fingerwave --frames 20 --seed 1 --out " + source.string());
  ASSERT_EQ(synth.status, 0) << synth.err;
  const std::string tracker = " --method hybrid --backend cpu --model " + (source / "hand_model.yaml").string() +
                              " --frames " + std::to_string(kFrames);
  const auto offline = RunHandtrack("track " + source.string() + " --init rest --out " +
                                    (dir / "offline.csv").string() + tracker);
  ASSERT_EQ(offline.status, 0) << offline.err;

  const LiveSession live = RunServedUntilNothingLost(
      "--from " + source.string() + " --fps 3 --first-host 140", "track --live",
      " --out " + (dir / "live.csv").string() + tracker + " --backgrounds " + source.string() +
          " --display off --sync-clock device",
      rig, dir / "live.json", dir / "serve.log");
  ASSERT_EQ(live.result.status, 0) << live.result.err;
  ASSERT_EQ(LostImages(live.stats), 0);
  EXPECT_NE(live.result.err.find("headless: --display off"), std::string::npos) << live.result.err;
  const nlohmann::json& stats = live.stats;
  ASSERT_EQ(stats["sets_superseded"].get<int>(), 0) << "the tracker fell behind and skipped frames: " << live.result.out;
  EXPECT_EQ(stats["method"], "hybrid");
  EXPECT_FALSE(stats["window"].get<bool>());
  const double mean_mm = MeanSiteDifferenceMm(dir / "offline.csv", dir / "live.csv", kFrames);
  std::cout << "live hybrid vs offline: mean site difference " << mean_mm << " mm over " << kFrames << " frames\n";
  EXPECT_LE(mean_mm, 0.5);
}

// A display number no X server uses yet.
int FreeDisplayNumber() {
  for (int n = 100 + ::getpid() % 400;; ++n) {
    if (!fs::exists("/tmp/.X11-unix/X" + std::to_string(n)) && !fs::exists("/tmp/.X" + std::to_string(n) + "-lock")) {
      return n;
    }
  }
}

// With an X display the live tracker opens its overlay window (on Xvfb, a virtual display);
// with an unreachable one it says so and runs headless, as it does with --display off.
TEST(LiveCli, LiveTrackingOpensTheOverlayWindowWhereADisplayExists) {
  const char* xvfb = "/usr/bin/Xvfb";
  if (!fs::exists(xvfb)) GTEST_SKIP() << xvfb << " is not installed (Debian package xvfb)";
  const fs::path dir = TempDir("live_window");
  const fs::path source = dir / "source", rig = dir / "rig.yaml";
  const auto synth = RunHandtrack("synth --motion fingerwave --frames 10 --seed 1 --out " + source.string());
  ASSERT_EQ(synth.status, 0) << synth.err;
  const int display = FreeDisplayNumber();
  const std::string socket = "/tmp/.X11-unix/X" + std::to_string(display);
  Background x(std::string(xvfb) + " :" + std::to_string(display) + " -nolisten tcp -screen 0 1280x800x24", dir / "xvfb.log");
  ServeFake server("--from " + source.string() + " --rig-out " + rig.string() + " --fps 10 --first-host 150",
                   dir / "serve.log");
  ASSERT_TRUE(x.WaitFor(socket, 20.0)) << testing::Slurp(dir / "xvfb.log");
  ASSERT_TRUE(server.WaitFor(rig, 20.0)) << testing::Slurp(dir / "serve.log");
  const std::string track = "track --live --rig " + rig.string() + " --method sog --backend cpu --frames 3 --init-pose " +
                            (source / "annotations" / "pose.csv").string() + " --out " + (dir / "live.csv").string() +
                            " --stats " + (dir / "live.json").string();

  const auto shown = RunHandtrack(track, "DISPLAY=:" + std::to_string(display));
  ASSERT_EQ(shown.status, 0) << shown.err;
  EXPECT_NE(shown.err.find("overlay window open"), std::string::npos) << shown.err;
  nlohmann::json stats = nlohmann::json::parse(testing::Slurp(dir / "live.json"));
  EXPECT_TRUE(stats["window"].get<bool>());
  EXPECT_EQ(stats["frames"].get<int>(), 3);

  const auto unreachable = RunHandtrack(track, "DISPLAY=:" + std::to_string(display + 1));
  ASSERT_EQ(unreachable.status, 0) << unreachable.err;
  EXPECT_NE(unreachable.err.find("headless: the X display ':" + std::to_string(display + 1) +
                                 "' does not accept a connection"),
            std::string::npos)
      << unreachable.err;
  stats = nlohmann::json::parse(testing::Slurp(dir / "live.json"));
  EXPECT_FALSE(stats["window"].get<bool>());
  EXPECT_EQ(ReadPosesCsv((dir / "live.csv").string()).size(), 3u);
  EXPECT_EQ(server.Stop(), 0);
}


// The rows of a poses file that is being written: what ReadPosesCsv reads of it now (every flush
// leaves a complete file), or -1 while it does not read.
int PosesOnDisk(const fs::path& csv) {
  try {
    return static_cast<int>(ReadPosesCsv(csv.string()).size());
  } catch (const Error&) {
    return -1;
  }
}

// Waits until the poses file holds at least `rows` rows.
bool WaitForPoses(const fs::path& csv, int rows, double seconds) {
  const auto end = std::chrono::steady_clock::now() + std::chrono::duration<double>(seconds);
  while (std::chrono::steady_clock::now() < end) {
    if (fs::exists(csv) && PosesOnDisk(csv) >= rows) return true;
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
  }
  return false;
}

// Sends `signal` and waits up to 10 s for the command to end: its exit status (-2: still
// running) and the seconds it took.
struct Ended {
  int status;
  double seconds;
};
Ended SignalAndWait(Background* command, int signal) {
  const auto sent = std::chrono::steady_clock::now();
  command->Signal(signal);
  const int status = command->WaitExit(10.0);
  return {status, std::chrono::duration<double>(std::chrono::steady_clock::now() - sent).count()};
}

// The cameras vanish mid-session (serve-fake killed outright), then the user presses Ctrl-C:
// the tracker stops within 2 s, exits 0, says which cameras it lost and when, and its poses file
// holds every pose it tracked.
TEST(LiveCli, LiveTrackingStopsWithinTwoSecondsOfSigintAfterTheCamerasVanish) {
  const fs::path dir = TempDir("live_vanish");
  const fs::path source = dir / "source", rig = dir / "rig.yaml", csv = dir / "live.csv";
  const auto synth = RunHandtrack("synth --motion fingerwave --frames 10 --seed 1 --out " + source.string());
  ASSERT_EQ(synth.status, 0) << synth.err;
  ServeFake server("--from " + source.string() + " --rig-out " + rig.string() + " --fps 10 --first-host 160",
                   dir / "serve.log");
  ASSERT_TRUE(server.WaitFor(rig, 20.0)) << testing::Slurp(dir / "serve.log");
  Handtrack tracker("track --live --rig " + rig.string() + " --out " + csv.string() +
                        " --method sog --backend cpu --display off --live-timeout 60 --init-pose " +
                        (source / "annotations" / "pose.csv").string() + " --stats " + (dir / "live.json").string(),
                    dir / "track.log");
  ASSERT_TRUE(WaitForPoses(csv, 3, 60.0)) << testing::Slurp(dir / "track.log");
  server.Signal(SIGKILL);
  EXPECT_EQ(server.WaitExit(5.0), 128 + SIGKILL);
  // Long enough for every camera to be reported lost (frame_timeout_s 2 s) and for the monitor to
  // be trying to reopen them, which Aravis makes wait on the dead cameras.
  std::this_thread::sleep_for(std::chrono::milliseconds(3500));
  const auto [status, seconds] = SignalAndWait(&tracker, SIGINT);
  const std::string log = testing::Slurp(dir / "track.log");
  ASSERT_NE(status, -2) << "still running 10 s after SIGINT:\n" << log;
  std::cout << "exit " << status << " " << seconds << " s after SIGINT; the tracker's log ends:\n"
            << log.substr(log.size() > 1500 ? log.size() - 1500 : 0);
  EXPECT_EQ(status, 0) << log;
  EXPECT_LE(seconds, 2.0) << log;
  EXPECT_NE(log.find("stopped by SIGINT"), std::string::npos) << log;
  EXPECT_NE(log.find("cameras lost during the session: 'rgb0' (127.0.0.160) at "), std::string::npos) << log;
  EXPECT_NE(log.find("'depth' (127.0.0.165) at "), std::string::npos) << log;
  const nlohmann::json stats = nlohmann::json::parse(testing::Slurp(dir / "live.json"));
  EXPECT_EQ(stats["stopped_by"], "SIGINT");
  EXPECT_EQ(stats["cameras"]["rgb0"]["lost"].get<int>(), 1);
  ASSERT_EQ(stats["cameras"]["rgb0"]["lost_at_s"].size(), 1u);
  EXPECT_GT(stats["cameras"]["rgb0"]["lost_at_s"][0].get<double>(), 0.0);
  const std::vector<PoseRecord> poses = ReadPosesCsv(csv.string());
  EXPECT_EQ(static_cast<int>(poses.size()), stats["frames"].get<int>());
  EXPECT_GE(poses.size(), 3u);
}

// The cameras vanish during a recording and the user presses Ctrl-C before they are reported
// lost: record stops within 2 s, exits 0, and leaves a dataset that reads, with every frame it
// says it wrote.
TEST(LiveCli, RecordStopsWithinTwoSecondsOfSigintAfterTheCamerasVanish) {
  const fs::path dir = TempDir("record_vanish");
  const fs::path source = dir / "source", rig = dir / "rig.yaml", rec = dir / "rec";
  const auto synth = RunHandtrack("synth --motion fingerwave --frames 10 --seed 1 --out " + source.string());
  ASSERT_EQ(synth.status, 0) << synth.err;
  ServeFake server("--from " + source.string() + " --rig-out " + rig.string() + " --fps 10 --first-host 190",
                   dir / "serve.log");
  ASSERT_TRUE(server.WaitFor(rig, 20.0)) << testing::Slurp(dir / "serve.log");
  Handtrack recorder("record --rig " + rig.string() + " --out " + rec.string() + " --timeout 60", dir / "record.log");
  // Frames are on disk once the writer has written some PNGs of the depth camera.
  const auto end = std::chrono::steady_clock::now() + std::chrono::seconds(60);
  while (std::chrono::steady_clock::now() < end &&
         !(fs::exists(rec / "depth") && std::distance(fs::directory_iterator(rec / "depth"), fs::directory_iterator()) >= 3)) {
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
  }
  server.Signal(SIGKILL);
  EXPECT_EQ(server.WaitExit(5.0), 128 + SIGKILL);
  std::this_thread::sleep_for(std::chrono::milliseconds(500));
  const auto [status, seconds] = SignalAndWait(&recorder, SIGINT);
  const std::string log = testing::Slurp(dir / "record.log");
  ASSERT_NE(status, -2) << "still running 10 s after SIGINT:\n" << log;
  EXPECT_EQ(status, 0) << log;
  EXPECT_LE(seconds, 2.0) << log;
  EXPECT_NE(log.find("(stopped by SIGINT)"), std::string::npos) << log;
  DatasetReader reader;
  reader.Open(rec.string());
  EXPECT_GE(reader.frame_count(), 3);
  EXPECT_NE(log.find("recorded " + std::to_string(reader.frame_count()) + " frames"), std::string::npos) << log;
}

// A tracker killed outright (SIGKILL: no handler runs) keeps the poses it tracked up to its last
// flush, at most a second before the kill, in a poses file that reads whole.
TEST(LiveCli, AKilledLiveTrackerKeepsItsPosesUpToTheLastSecond) {
  constexpr double kFps = 10.0;
  const fs::path dir = TempDir("live_killed");
  const fs::path source = dir / "source", rig = dir / "rig.yaml", csv = dir / "live.csv";
  const auto synth = RunHandtrack("synth --motion fingerwave --frames 10 --seed 1 --out " + source.string());
  ASSERT_EQ(synth.status, 0) << synth.err;
  ServeFake server("--from " + source.string() + " --rig-out " + rig.string() + " --fps 10 --first-host 170",
                   dir / "serve.log");
  ASSERT_TRUE(server.WaitFor(rig, 20.0)) << testing::Slurp(dir / "serve.log");
  Handtrack tracker("track --live --rig " + rig.string() + " --out " + csv.string() +
                        " --method sog --backend cpu --display off --stream jsonl --init-pose " +
                        (source / "annotations" / "pose.csv").string(),
                    dir / "track.log");
  ASSERT_TRUE(WaitForPoses(csv, 1, 60.0)) << testing::Slurp(dir / "track.log");
  std::this_thread::sleep_for(std::chrono::milliseconds(3000));
  tracker.Signal(SIGKILL);
  ASSERT_EQ(tracker.WaitExit(5.0), 128 + SIGKILL);
  // --stream prints each pose as it is tracked (flushed per line): what the tracker had.
  int streamed = 0;
  std::istringstream lines(testing::Slurp(dir / "track.log"));
  for (std::string line; std::getline(lines, line);) streamed += line.rfind("{\"frame\"", 0) == 0 ? 1 : 0;
  const int on_disk = PosesOnDisk(csv);
  std::cout << streamed << " poses tracked, " << on_disk << " on disk at the kill\n";
  ASSERT_GE(on_disk, 0) << "the poses file does not read: " << testing::Slurp(csv);
  EXPECT_GE(streamed, 20);
  EXPECT_LE(on_disk, streamed);
  EXPECT_GE(on_disk, streamed - static_cast<int>(kFps * 1.0) - 1) << "more than a second of poses lost";
  EXPECT_EQ(server.Stop(), 0);
}

// 1 % of the packets lost: frames fail and are counted, tracking goes on, nothing crashes.
TEST(LiveCli, LiveTrackingGoesOnUnderOnePercentPacketLoss) {
  const fs::path dir = TempDir("live_loss");
  const fs::path source = dir / "source", rig = dir / "rig.yaml";
  const auto synth = RunHandtrack("synth --motion fingerwave --frames 6 --seed 1 --out " + source.string());
  ASSERT_EQ(synth.status, 0) << synth.err;
  ServeFake server("--from " + source.string() + " --rig-out " + rig.string() + " --fps 10 --loss 10 --first-host 100",
                   dir / "serve.log");
  ASSERT_TRUE(server.WaitFor(rig, 20.0)) << testing::Slurp(dir / "serve.log");
  const auto live = RunHandtrack("track --live --rig " + rig.string() + " --out " + (dir / "live.csv").string() +
                                 " --method sog --backend cpu --frames 5 --init-pose " +
                                 (source / "annotations" / "pose.csv").string() + " --stats " + (dir / "live.json").string());
  EXPECT_EQ(server.Stop(), 0);
  ASSERT_EQ(live.status, 0) << live.out << live.err;
  const nlohmann::json stats = nlohmann::json::parse(testing::Slurp(dir / "live.json"));
  EXPECT_EQ(stats["frames"].get<int>(), 5);
  uint64_t failed = 0;
  for (const auto& [name, c] : stats["cameras"].items()) failed += c["failed"].get<uint64_t>();
  EXPECT_GT(failed, 0u) << live.out;
  EXPECT_EQ(ReadPosesCsv((dir / "live.csv").string()).size(), 5u);
}

}  // namespace
}  // namespace handtrack
