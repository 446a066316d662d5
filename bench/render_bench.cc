// The synthetic renderer: a full frame of the default rig (5 RGB + 1 depth camera, every sensor
// effect on) as the data generator pays it, with and without motion blur, and the rasteriser
// alone for one camera. "fps" is frames (or rasterisations) per second of wall time.
// Run: build/bench/render_bench --benchmark_out=render.json --benchmark_out_format=json
#include <benchmark/benchmark.h>


#include "model/kinematics.h"
#include "model/model_io.h"
#include "render/rasteriser.h"
#include "render/renderer.h"
#include "rig/rig.h"

namespace handtrack {
namespace {

void SetFps(benchmark::State& state) {
  state.counters["fps"] = benchmark::Counter(static_cast<double>(state.iterations()),
                                             benchmark::Counter::kIsRate);
}

// range(0): motion_blur_subframes; range(1): threads (0 = all cores). With one thread the CPU
// column is the whole cost of a frame.
void BM_RenderFullRig(benchmark::State& state) {
  const HandModel model = DefaultHandModel();
  RenderOptions options;
  options.motion_blur_subframes = static_cast<int>(state.range(0));
  options.num_threads = static_cast<int>(state.range(1));
  const Renderer renderer(model, DefaultRig(), options, 1);
  const Pose previous = PalmTowardDepthCamera(model);
  Pose pose = previous;
  pose[kTx] += 10.0;
  pose[kIndexPipFlex] = 0.4;
  int frame = 0;
  for (auto _ : state) {
    RenderedFrame out = renderer.Render(pose, frame++, &previous);
    benchmark::DoNotOptimize(out.depth.data);
  }
  SetFps(state);
}
BENCHMARK(BM_RenderFullRig)
    ->Args({1, 0})
    ->Args({1, 1})
    ->Args({4, 0})
    ->ArgNames({"subframes", "threads"})
    ->Unit(benchmark::kMillisecond)->UseRealTime();

// The hand mesh into one RGB camera's cleared buffers (no background, no sensor effects).
void BM_RasteriseOneCamera(benchmark::State& state) {
  const HandModel model = DefaultHandModel();
  const Rig rig = DefaultRig();
  const Camera& camera = rig.cameras[rig.RgbCameraIndices()[0]];
  HandKinematics kinematics(model);
  kinematics.Update(PalmTowardDepthCamera(model));
  const std::vector<Eigen::Vector3f> vertices = kinematics.MeshVertices();
  const std::vector<Eigen::Vector3f> normals = render::VertexNormals(vertices, model.mesh.triangles);
  const std::vector<Eigen::Vector3f> colours(vertices.size(), Eigen::Vector3f(130, 160, 215));
  const render::RasterMesh mesh{&vertices, &model.mesh.triangles, &colours, &normals,
                                render::kSurfaceHand};
  render::RasterTarget target;
  for (auto _ : state) {
    target.Reset(camera.width, camera.height, /*with_colour=*/true, /*with_facing=*/false);
    render::Rasterise(camera, mesh, /*cull_back_faces=*/true, &target);
    benchmark::DoNotOptimize(target.z.data);
  }
  SetFps(state);
}
BENCHMARK(BM_RasteriseOneCamera)->Unit(benchmark::kMillisecond);

}  // namespace
}  // namespace handtrack

BENCHMARK_MAIN();
