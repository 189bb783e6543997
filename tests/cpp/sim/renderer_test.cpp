// Tests the offscreen renderer (renderer.h) on each GL backend that works here: the
// shaded colour and place of a box, the map's pixels, the clear colour, bit-identical
// images across calls, renderers and processes, and the errors.
#include "mlr/sim/renderer.h"

#include <fcntl.h>
#include <gtest/gtest.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cmath>
#include <cstdlib>
#include <map>
#include <stdexcept>
#include <string>
#include <thread>
#include <vector>

#include "../test_data.h"
#include "gl_context.h"

extern char** environ;

namespace mlr::sim {
namespace {

using mlr::testing::throws_with;

constexpr uint8_t kClear = 160;  // the clear colour, grey

// the shade of a face with outward normal n, as renderer.cpp computes it
double shade(double nx, double ny, double nz) {
  const double lx = 0.5, ly = 0.3, lz = 0.8, norm = std::sqrt(lx * lx + ly * ly + lz * lz);
  return 0.6 + 0.4 * (nx * lx + ny * ly + nz * lz) / norm;
}

std::array<int, 3> shaded(Color c, double s) {
  return {static_cast<int>(std::lround(255 * c.r * s)), static_cast<int>(std::lround(255 * c.g * s)),
          static_cast<int>(std::lround(255 * c.b * s))};
}

Box make_box(double cx, double cy, double cz, double hx, double hy, double hz, Color color, double yaw = 0) {
  Box b;
  b.cx = cx, b.cy = cy, b.cz = cz, b.hx = hx, b.hy = hy, b.hz = hz, b.yaw = yaw, b.color = color;
  return b;
}

// an image with pixel access
struct Picture {
  int width, height;
  std::vector<uint8_t> rgb;
  Picture(int w, int h) : width(w), height(h), rgb(size_t(w) * h * 3, 0) {}
  std::array<int, 3> at(int col, int row) const {
    const uint8_t* p = &rgb[(size_t(row) * width + col) * 3];
    return {p[0], p[1], p[2]};
  }
};

// a small warehouse: floor, four walls of different colours, two racks of cartons
// (some turned), and a robot with a mast as the dynamic boxes
std::vector<Box> hall() {
  std::vector<Box> boxes;
  boxes.push_back(make_box(10, 10, -0.05, 10, 10, 0.05, {0.55, 0.55, 0.52}));
  boxes.push_back(make_box(10, 20, 1.5, 10, 0.1, 1.5, {0.7, 0.2, 0.2}));
  boxes.push_back(make_box(10, 0, 1.5, 10, 0.1, 1.5, {0.2, 0.3, 0.7}));
  boxes.push_back(make_box(0, 10, 1.5, 0.1, 10, 1.5, {0.85, 0.5, 0.15}));
  boxes.push_back(make_box(20, 10, 1.5, 0.1, 10, 1.5, {0.15, 0.6, 0.6}));
  for (double x : {6.0, 14.0}) {
    for (int k = 0; k < 8; ++k) {
      const double y = 4 + 1.5 * k;
      boxes.push_back(make_box(x, y, 1.3, 0.05, 0.05, 1.3, {0.15, 0.25, 0.55}));
      const Color carton{0.5f + 0.05f * k, 0.4f, 0.25f + 0.04f * k};
      boxes.push_back(make_box(x, y + 0.7, 0.3 + 0.9 * (k % 3), 0.45, 0.5, 0.3, carton, 0.1 * k));
    }
  }
  return boxes;
}

std::vector<Box> robot(double x, double y, double yaw) {
  return {
      make_box(x, y, 0.6, 0.8, 0.5, 0.6, {0.9, 0.7, 0.1}, yaw),
      make_box(x + 0.9 * std::cos(yaw), y + 0.9 * std::sin(yaw), 1.2, 0.05, 0.4, 1.2, {0.2, 0.2, 0.2}, yaw)};
}

Camera hall_camera() {
  Camera camera;
  camera.position = {3, 2, 1.6};
  camera.yaw = 1.1;
  camera.pitch = -0.2;
  return camera;
}

Picture render_hall(Renderer& renderer) {
  Picture picture(renderer.width(), renderer.height());
  renderer.render(hall_camera(), robot(4, 4, 0.7), picture.rgb.data());
  return picture;
}

// why a backend cannot draw here, empty if it can (found once per process)
const std::string& unavailable(const std::string& backend) {
  static std::map<std::string, std::string> reasons;
  auto found = reasons.find(backend);
  if (found != reasons.end()) return found->second;
  std::string reason;
  try {
    Renderer probe(4, 4, backend);
    std::vector<uint8_t> rgb(4 * 4 * 3);
    probe.render(Camera{}, {}, rgb.data());
  } catch (const std::runtime_error& e) {
    reason = e.what();
  }
  return reasons[backend] = reason;
}

class RendererBackend : public ::testing::TestWithParam<std::string> {
 protected:
  void SetUp() override {
    // scripts/debian-packages.txt installs both backends: one missing is a failure
    const std::string& reason = unavailable(GetParam());
    ASSERT_TRUE(reason.empty()) << GetParam() << " is unavailable here: " << reason;
  }
};

// auto picks OSMesa first, and says why when neither works
TEST(RendererBackends, AtLeastOneWorks) {
  const std::string& osmesa = unavailable("osmesa");
  const std::string& egl = unavailable("egl");
  EXPECT_TRUE(osmesa.empty() || egl.empty()) << "no GL backend works: osmesa: " << osmesa << "; egl: " << egl;
  Renderer renderer(4, 4);
  std::vector<uint8_t> rgb(4 * 4 * 3);
  if ((osmesa.empty() || egl.empty()) && !std::getenv("MLR_GL_BACKEND")) {
    renderer.render(Camera{}, {}, rgb.data());
    EXPECT_EQ(renderer.backend(), osmesa.empty() ? "osmesa" : "egl") << "auto tries OSMesa first";
  }
}

TEST_P(RendererBackend, EmptySceneIsTheClearColour) {
  Renderer renderer(37, 23, GetParam());  // odd widths: rows are not padded
  EXPECT_EQ(renderer.backend(), "") << "the context is made on the first draw";
  Picture picture(37, 23);
  renderer.render(Camera{}, {}, picture.rgb.data());
  EXPECT_EQ(renderer.backend(), GetParam());
  EXPECT_EQ(picture.rgb, std::vector<uint8_t>(picture.rgb.size(), kClear));
  std::fill(picture.rgb.begin(), picture.rgb.end(), 0);
  renderer.render_top_down(0, 0, 10, 10, {}, picture.rgb.data());
  EXPECT_EQ(picture.rgb, std::vector<uint8_t>(picture.rgb.size(), kClear));
}

// the face toward the camera fills the centre in its shaded colour; the corners,
// outside the box, keep the clear colour
TEST_P(RendererBackend, BoxInFrontFillsTheCentre) {
  const Color colour{1.0, 0.5, 0.25};
  Renderer renderer(64, 48, GetParam());
  Picture picture(64, 48);
  Camera camera;
  camera.position = {0, 0, 1};
  // looking along +x at the box's -x face
  renderer.render(camera, {make_box(3, 0, 1, 0.5, 0.6, 0.4, colour)}, picture.rgb.data());
  EXPECT_EQ(picture.at(32, 24), shaded(colour, shade(-1, 0, 0)));
  EXPECT_EQ(picture.at(0, 0), (std::array<int, 3>{kClear, kClear, kClear}));
  EXPECT_EQ(picture.at(63, 47), (std::array<int, 3>{kClear, kClear, kClear}));
  // yaw is counter-clockwise: pi/2 looks along +y, at a box's -y face
  camera.yaw = kPi / 2;
  renderer.render(camera, {make_box(0, 3, 1, 0.6, 0.5, 0.4, colour)}, picture.rgb.data());
  EXPECT_EQ(picture.at(32, 24), shaded(colour, shade(0, -1, 0)));
  // negative pitch looks down, at a box's top
  camera.yaw = 0;
  camera.pitch = -kPi / 4;
  renderer.render(camera, {make_box(2, 0, -1.5, 0.4, 0.4, 0.5, colour)}, picture.rgb.data());
  EXPECT_EQ(picture.at(32, 24), shaded(colour, shade(0, 0, 1)));
}

// what is to the camera's left is on the image's left, what is above is at the top
TEST_P(RendererBackend, ImageIsUprightAndNotMirrored) {
  const Color red{1, 0, 0}, blue{0, 0, 1};
  Renderer renderer(80, 60, GetParam());
  Picture picture(80, 60);
  Camera camera;
  camera.position = {0, 0, 1};
  // looking along +x: +y is to the left, +z up
  renderer.render(camera, {make_box(5, 1.5, 1, 0.1, 0.3, 0.3, red), make_box(5, 0, 2.5, 0.1, 0.3, 0.3, blue)},
                  picture.rgb.data());
  EXPECT_EQ(picture.at(21, 30), shaded(red, shade(-1, 0, 0))) << "the box at +y is not on the left";
  EXPECT_EQ(picture.at(64, 30), (std::array<int, 3>{kClear, kClear, kClear}));
  EXPECT_EQ(picture.at(40, 11), shaded(blue, shade(-1, 0, 0))) << "the box above is not at the top";
  EXPECT_EQ(picture.at(40, 52), (std::array<int, 3>{kClear, kClear, kClear}));
}

// the map is 0.1 m a pixel: a box over [2, 3] x [1, 2] covers columns 20..29 and,
// +y being up, rows 30..39 of the 50; it hides the floor under it, and a turned box
// covers the pixels whose centres fall in it
TEST_P(RendererBackend, TopDownMapPutsBoxesAtTheirPixels) {
  const Color green{0, 1, 0}, floor_grey{0.5, 0.5, 0.5}, white{1, 1, 1};
  Renderer renderer(100, 50, GetParam());
  renderer.set_static({make_box(5, 2.5, -0.05, 5, 2.5, 0.05, floor_grey)});
  Picture picture(100, 50);
  const Box turned = make_box(7.5, 3.5, 0.2, 0.8, 0.3, 0.2, white, 0.6);
  renderer.render_top_down(0, 0, 10, 5, {make_box(2.5, 1.5, 0.5, 0.5, 0.5, 0.5, green), turned},
                           picture.rgb.data());
  const auto top_green = shaded(green, shade(0, 0, 1)), top_floor = shaded(floor_grey, shade(0, 0, 1));
  const auto top_white = shaded(white, shade(0, 0, 1));
  int mismatches = 0;
  for (int row = 0; row < 50; ++row) {
    for (int col = 0; col < 100; ++col) {
      const double x = 0.1 * col + 0.05, y = 5 - 0.1 * row - 0.05;  // the pixel's centre
      const double c = std::cos(turned.yaw), s = std::sin(turned.yaw);
      const double u = c * (x - turned.cx) + s * (y - turned.cy),
                   v = -s * (x - turned.cx) + c * (y - turned.cy);
      const bool in_green = col >= 20 && col <= 29 && row >= 30 && row <= 39;
      // pixels within 0.02 m of the turned box's edge may go either way
      const double edge = std::min(turned.hx - std::abs(u), turned.hy - std::abs(v));
      if (std::abs(edge) < 0.02) continue;
      const auto expected = in_green ? top_green : edge > 0 ? top_white : top_floor;
      if (picture.at(col, row) != expected && ++mismatches <= 5) {
        ADD_FAILURE() << "pixel (col " << col << ", row " << row << ") is " << picture.at(col, row)[0] << ","
                      << picture.at(col, row)[1] << "," << picture.at(col, row)[2] << ", expected "
                      << expected[0] << "," << expected[1] << "," << expected[2];
      }
    }
  }
  EXPECT_EQ(mismatches, 0);
}

// static boxes set after the first draw replace the earlier ones
TEST_P(RendererBackend, StaticBoxesCanBeReplaced) {
  const Color colour{0.2, 0.8, 0.4};
  Renderer renderer(32, 32, GetParam());
  Picture picture(32, 32);
  renderer.set_static({make_box(5, 5, 0, 1, 1, 1, colour)});
  renderer.render_top_down(0, 0, 10, 10, {}, picture.rgb.data());
  EXPECT_EQ(picture.at(16, 16), shaded(colour, shade(0, 0, 1)));
  renderer.set_static({});
  renderer.render_top_down(0, 0, 10, 10, {}, picture.rgb.data());
  EXPECT_EQ(picture.at(16, 16), (std::array<int, 3>{kClear, kClear, kClear}));
}

// the same scene gives the same bytes: again, from a second renderer, and after the
// other renderer (another context in the same thread) has drawn something else
TEST_P(RendererBackend, ImagesAreIdenticalAcrossCallsAndRenderers) {
  Renderer first(160, 120, GetParam()), second(160, 120, GetParam());
  first.set_static(hall());
  second.set_static(hall());
  const Picture reference = render_hall(first);
  EXPECT_NE(reference.rgb, std::vector<uint8_t>(reference.rgb.size(), kClear)) << "nothing was drawn";
  EXPECT_EQ(render_hall(first).rgb, reference.rgb);
  EXPECT_EQ(render_hall(second).rgb, reference.rgb);
  Picture other(160, 120);
  Camera elsewhere = hall_camera();
  elsewhere.yaw += 2;
  second.render(elsewhere, {}, other.rgb.data());
  EXPECT_NE(other.rgb, reference.rgb);
  EXPECT_EQ(render_hall(first).rgb, reference.rgb);
  // a renderer moved keeps its context
  Renderer moved = std::move(first);
  EXPECT_EQ(render_hall(moved).rgb, reference.rgb);
}

// one thread at a time, but not always the same one: a renderer made and used in one
// thread draws the same in another (EGL refuses a context still current elsewhere)
TEST_P(RendererBackend, ImagesAreIdenticalAcrossThreads) {
  Renderer renderer(160, 120, GetParam());
  renderer.set_static(hall());
  const Picture reference = render_hall(renderer);
  for (int round = 0; round < 2; ++round) {
    std::string error;
    Picture there(160, 120);
    std::thread other([&] {
      try {
        there = render_hall(renderer);
      } catch (const std::exception& e) {
        error = e.what();
      }
    });
    other.join();
    EXPECT_EQ(error, "");
    EXPECT_EQ(there.rgb, reference.rgb);
    EXPECT_EQ(render_hall(renderer).rgb, reference.rgb);
  }
}

// the child of ImagesAreIdenticalAcrossProcesses: renders the hall and writes the bytes
// to the file the parent names (disabled: run only by that test)
TEST(DISABLED_RendererChild, WritesTheHall) {
  const char* path = std::getenv("MLR_RENDERER_TEST_OUT");
  const char* backend = std::getenv("MLR_RENDERER_TEST_BACKEND");
  ASSERT_TRUE(path && backend);
  Renderer renderer(160, 120, backend);
  renderer.set_static(hall());
  const Picture picture = render_hall(renderer);
  mlr::testing::write_bytes(path, std::string(picture.rgb.begin(), picture.rgb.end()));
}

TEST_P(RendererBackend, ImagesAreIdenticalAcrossProcesses) {
  Renderer renderer(160, 120, GetParam());
  renderer.set_static(hall());
  const Picture here = render_hall(renderer);

  // a fresh process of this test binary (spawned, not forked: this one has contexts),
  // with another llvmpipe thread count than this one's: tiles are shaded by whichever
  // thread, and that must not show
  mlr::testing::TempDir dir;
  const std::string out = dir.file("hall.rgb");
  const char* threads = std::getenv("LP_NUM_THREADS");
  std::vector<std::string> environment = {
      "MLR_RENDERER_TEST_OUT=" + out, "MLR_RENDERER_TEST_BACKEND=" + GetParam(),
      threads && std::string(threads) == "0" ? "LP_NUM_THREADS=2" : "LP_NUM_THREADS=0"};
  for (char** e = environ; *e; ++e) {
    if (std::string(*e).rfind("LP_NUM_THREADS=", 0) != 0) environment.emplace_back(*e);
  }
  std::vector<char*> envp;
  for (auto& e : environment) envp.push_back(e.data());
  envp.push_back(nullptr);
  std::string program = "/proc/self/exe", filter = "--gtest_filter=DISABLED_RendererChild.WritesTheHall",
              disabled = "--gtest_also_run_disabled_tests";
  char* argv[] = {program.data(), filter.data(), disabled.data(), nullptr};
  posix_spawn_file_actions_t quiet;  // the child's report would clutter this one's
  posix_spawn_file_actions_init(&quiet);
  posix_spawn_file_actions_addopen(&quiet, 1, "/dev/null", O_WRONLY, 0);
  pid_t child = 0;
  const int spawned = posix_spawn(&child, "/proc/self/exe", &quiet, nullptr, argv, envp.data());
  posix_spawn_file_actions_destroy(&quiet);
  ASSERT_EQ(spawned, 0);
  int status = 0;
  ASSERT_EQ(waitpid(child, &status, 0), child);
  ASSERT_TRUE(WIFEXITED(status) && WEXITSTATUS(status) == 0) << "the child failed, status " << status;
  const std::string there = mlr::testing::read_bytes(out);
  EXPECT_EQ(there, std::string(here.rgb.begin(), here.rgb.end()));
}

// a fork of a process whose contexts started llvmpipe's threads gets an error at its
// first draw, not a hang; with LP_NUM_THREADS=0 it draws (the child is killed after
// 20 s should it hang)
TEST_P(RendererBackend, ForkedChildFailsInsteadOfHanging) {
  Renderer parent(16, 12, GetParam());
  Picture picture(16, 12);
  parent.render(Camera{}, {}, picture.rgb.data());
  const char* threads = std::getenv("LP_NUM_THREADS");
  const bool threaded = !(threads && std::string(threads) == "0");
  const pid_t child = fork();
  ASSERT_GE(child, 0);
  if (child == 0) {
    alarm(20);
    int code = 0;
    for (int k = 0; k < 2; ++k) {
      try {
        Renderer fresh(16, 12, GetParam());
        (k == 0 ? parent : fresh).render(Camera{}, {}, picture.rgb.data());
        code |= threaded ? 1 << k : 0;
      } catch (const std::runtime_error& e) {
        const bool named = std::string(e.what()).find("is a fork of process") != std::string::npos;
        code |= threaded && named ? 0 : 4 << k;
      }
    }
    _exit(code);
  }
  int status = 0;
  ASSERT_EQ(waitpid(child, &status, 0), child);
  ASSERT_TRUE(WIFEXITED(status)) << "the child hung (killed by signal " << WTERMSIG(status) << ")";
  EXPECT_EQ(WEXITSTATUS(status), 0) << "bits: 1, 2 drew with threads; 4, 8 threw the wrong error (old "
                                       "renderer, new renderer)";
}

INSTANTIATE_TEST_SUITE_P(Renderer, RendererBackend, ::testing::Values("osmesa", "egl"),
                         [](const auto& info) { return info.param; });

// contexts of both backends in one thread share Mesa's dispatch: switching between
// them must leave each renderer drawing into its own context
TEST(RendererBackends, OsmesaAndEglInterleave) {
  for (const char* backend : {"osmesa", "egl"}) {
    ASSERT_TRUE(unavailable(backend).empty()) << backend << " is unavailable here: " << unavailable(backend);
  }
  Renderer osmesa(160, 120, "osmesa"), egl(160, 120, "egl");
  osmesa.set_static(hall());
  egl.set_static(hall());
  Camera elsewhere = hall_camera();
  elsewhere.yaw += 2;
  auto render = [](Renderer& renderer, const Camera& camera) {
    Picture picture(160, 120);
    renderer.render(camera, {}, picture.rgb.data());
    return picture.rgb;
  };
  const auto osmesa_here = render(osmesa, hall_camera()), osmesa_there = render(osmesa, elsewhere);
  const auto egl_here = render(egl, hall_camera()), egl_there = render(egl, elsewhere);
  ASSERT_NE(osmesa_here, osmesa_there);
  for (int round = 0; round < 3; ++round) {
    EXPECT_EQ(render(osmesa, hall_camera()), osmesa_here);
    EXPECT_EQ(render(egl, elsewhere), egl_there);
    EXPECT_EQ(render(osmesa, elsewhere), osmesa_there);
    EXPECT_EQ(render(egl, hall_camera()), egl_here);
  }
  // both are llvmpipe here, but nothing promises the same pixels from both
  if (osmesa_here != egl_here) std::printf("note: osmesa and egl images differ\n");
  EXPECT_EQ(osmesa.backend(), "osmesa");
  EXPECT_EQ(egl.backend(), "egl");
}

TEST(RendererErrors, BadSizesAndBackendNames) {
  EXPECT_TRUE(throws_with<std::invalid_argument>([] { Renderer(0, 10); }, "size is 0 x 10"));
  EXPECT_TRUE(throws_with<std::invalid_argument>([] { Renderer(10, -3); }, "size is 10 x -3"));
  EXPECT_TRUE(throws_with<std::invalid_argument>([] { Renderer(20000, 10); }, "size is 20000 x 10"));
  EXPECT_TRUE(throws_with<std::invalid_argument>([] { Renderer(10, 10, "vulkan"); }, "'vulkan'"));
  EXPECT_TRUE(throws_with<std::invalid_argument>([] { GlContext::create(10, 10, "glx"); }, "'glx'"));
  EXPECT_TRUE(throws_with<std::invalid_argument>([] { GlContext::create(0, 10, "auto"); }, "0 x 10"));
}

// a bad camera or map rectangle is the caller's mistake, found before any GL work
TEST(RendererErrors, BadCameraAndRectangle) {
  Renderer renderer(8, 8);
  std::vector<uint8_t> rgb(8 * 8 * 3);
  Camera camera;
  camera.vertical_fov = 0;
  EXPECT_TRUE(
      throws_with<std::invalid_argument>([&] { renderer.render(camera, {}, rgb.data()); }, "vertical_fov 0"));
  camera = Camera{};
  camera.near = 2, camera.far = 1;
  EXPECT_TRUE(throws_with<std::invalid_argument>([&] { renderer.render(camera, {}, rgb.data()); }, "near 2"));
  EXPECT_TRUE(throws_with<std::invalid_argument>(
      [&] { renderer.render_top_down(5, 0, 5, 10, {}, rgb.data()); }, "expected x0 < x1"));
  EXPECT_TRUE(throws_with<std::invalid_argument>(
      [&] { renderer.render_top_down(0, 1, 5, 0, {}, rgb.data()); }, "expected x0 < x1 and y0 < y1"));
  EXPECT_EQ(renderer.backend(), "") << "no context for a call that was refused";
}

// MLR_GL_BACKEND picks the backend of "auto", and a bad value is named
TEST(RendererErrors, EnvironmentPicksTheBackend) {
  const char* saved = std::getenv("MLR_GL_BACKEND");
  const std::string before = saved ? saved : "";
  setenv("MLR_GL_BACKEND", "directx", 1);
  EXPECT_TRUE(throws_with<std::invalid_argument>([] { GlContext::create(4, 4, "auto"); },
                                                 "MLR_GL_BACKEND is 'directx'"));
  for (const char* backend : {"osmesa", "egl"}) {
    if (!unavailable(backend).empty()) continue;
    setenv("MLR_GL_BACKEND", backend, 1);
    EXPECT_EQ(GlContext::create(4, 4, "auto")->name(), backend);
  }
  if (saved) {
    setenv("MLR_GL_BACKEND", before.c_str(), 1);
  } else {
    unsetenv("MLR_GL_BACKEND");
  }
}

}  // namespace
}  // namespace mlr::sim
