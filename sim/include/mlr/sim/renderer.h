// Offscreen rendering of the simulated world with OpenGL through OSMesa, or EGL
// surfaceless when OSMesa is missing (see gl_context.h): coloured boxes with simple
// directional shading, written as RGB rows top-down into a caller's buffer.
#pragma once

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "mlr/sim/scene.h"

namespace mlr::sim {

class Renderer {
 public:
  /// A renderer of width x height pixels. The GL context is created on the first
  /// draw (so that constructing an environment in a process that will fork does not
  /// start the rasterizer's threads). backend: "auto" (OSMesa, then EGL), "osmesa"
  /// or "egl". Throws std::invalid_argument for a bad size or backend name.
  Renderer(int width, int height, std::string backend = "auto");
  ~Renderer();
  Renderer(Renderer&&) noexcept;
  Renderer& operator=(Renderer&&) noexcept;

  /// The boxes that do not move (walls, racks, floor, markings): uploaded once.
  void set_static(const std::vector<Box>& boxes);
  /// A perspective view: rgb gets height x width x 3 bytes, row 0 at the top. The
  /// boxes in `dynamic` (the robot, pallets) are drawn as well. Throws
  /// std::runtime_error naming the backends tried if no GL context can be made.
  void render(const Camera& camera, const std::vector<Box>& dynamic, uint8_t* rgb);
  /// An orthographic view straight down on the rectangle [x0, x1] x [y0, y1] (+x to
  /// the right, +y up in the image): a map.
  void render_top_down(double x0, double y0, double x1, double y1, const std::vector<Box>& dynamic,
                       uint8_t* rgb);

  int width() const noexcept;
  int height() const noexcept;
  /// The backend in use ("osmesa" or "egl"), empty before the first draw.
  std::string backend() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace mlr::sim
