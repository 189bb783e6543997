// The offscreen renderer (see renderer.h): boxes become triangles with one colour per
// face, shaded once on the CPU, drawn by fixed-function GL into a framebuffer object.
#define GL_GLEXT_PROTOTYPES 1  // declarations only, for decltype: nothing is linked
#include "mlr/sim/renderer.h"

#include <GL/gl.h>
#include <GL/glext.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstddef>
#include <cstdio>
#include <cstring>
#include <limits>
#include <stdexcept>

#include "gl_context.h"

namespace mlr::sim {
namespace {

// every GL function used, loaded through the context: no libGL is linked
// clang-format off
#define MLR_GL_FUNCTIONS(X)                                                                    \
  X(BindBuffer) X(BindFramebuffer) X(BindRenderbuffer) X(BufferData) X(CheckFramebufferStatus)  \
  X(Clear) X(ClearColor) X(ColorPointer) X(CullFace) X(DeleteBuffers) X(DeleteFramebuffers)     \
  X(DeleteRenderbuffers) X(DepthFunc) X(Disable) X(DrawElements) X(Enable) X(EnableClientState) \
  X(FramebufferRenderbuffer) X(FrontFace) X(GenBuffers) X(GenFramebuffers) X(GenRenderbuffers)  \
  X(GetError) X(LoadMatrixd) X(MatrixMode) X(PixelStorei) X(ReadBuffer) X(ReadPixels)           \
  X(RenderbufferStorage) X(ShadeModel) X(VertexPointer) X(Viewport)
// clang-format on

struct Gl {
#define MLR_GL_DECLARE(fn) decltype(&::gl##fn) fn = nullptr;
  MLR_GL_FUNCTIONS(MLR_GL_DECLARE)
#undef MLR_GL_DECLARE
};

Gl load_gl(const GlContext& context) {
  Gl gl;
#define MLR_GL_LOAD(fn)                                                          \
  gl.fn = reinterpret_cast<decltype(gl.fn)>(context.get_proc_address("gl" #fn)); \
  if (!gl.fn) throw std::runtime_error("Renderer: " + context.name() + " has no gl" #fn);
  MLR_GL_FUNCTIONS(MLR_GL_LOAD)
#undef MLR_GL_LOAD
  return gl;
}

// a vertex as GL reads it: position, then colour (alpha unused)
struct Vertex {
  float x, y, z;
  uint8_t r, g, b, a;
};
static_assert(sizeof(Vertex) == 16);

// the light: a fixed direction (from the surface toward the light, high and slightly
// to one side) and a shade a + b * dot(n, light) that is never black, so that all six
// faces of a box differ and its edges show: top 0.92, +x 0.80, +y 0.72, -y 0.48,
// -x 0.40, bottom 0.28 (for a box with yaw 0)
constexpr double kLight[3] = {0.5, 0.3, 0.8};  // normalized below
constexpr double kAmbient = 0.6, kDiffuse = 0.4;
// the clear colour, a neutral ceiling grey, exact in 8 bits
constexpr uint8_t kClearGrey = 160;

double face_shade(double nx, double ny, double nz) {
  const double norm = std::sqrt(kLight[0] * kLight[0] + kLight[1] * kLight[1] + kLight[2] * kLight[2]);
  return kAmbient + kDiffuse * (nx * kLight[0] + ny * kLight[1] + nz * kLight[2]) / norm;
}

uint8_t to_byte(double v) { return static_cast<uint8_t>(std::lround(255.0 * std::clamp(v, 0.0, 1.0))); }

// a face of a box: its outward normal and where its plane is (n . x = offset on it)
struct Face {
  double nx, ny, nz, offset;
};

constexpr uint32_t kFacesPerBox = 6, kCornersPerFace = 4;

// appends the six faces of a box: four corners each, counter-clockwise seen from
// outside, in the face's shaded colour
void append_box(const Box& box, std::vector<Vertex>& vertices, std::vector<Face>& faces) {
  const double c = std::cos(box.yaw), s = std::sin(box.yaw);
  const double half[3] = {std::abs(box.hx), std::abs(box.hy), std::abs(box.hz)};
  // the box's axes in the world: u (its x), v (its y), and z
  const double axes[3][3] = {{c, s, 0}, {-s, c, 0}, {0, 0, 1}};
  auto corner = [&](const int (&k)[3]) {
    double x = box.cx, y = box.cy, z = box.cz;
    for (int a = 0; a < 3; ++a) {
      const double h = k[a] ? half[a] : -half[a];
      x += h * axes[a][0], y += h * axes[a][1], z += h * axes[a][2];
    }
    return std::array<float, 3>{static_cast<float>(x), static_cast<float>(y), static_cast<float>(z)};
  };
  for (int axis = 0; axis < 3; ++axis) {
    for (int side = 0; side < 2; ++side) {
      const double sign = side ? 1.0 : -1.0;
      const double n[3] = {sign * axes[axis][0], sign * axes[axis][1], sign * axes[axis][2]};
      faces.push_back({n[0], n[1], n[2], n[0] * box.cx + n[1] * box.cy + n[2] * box.cz + half[axis]});
      const double shade = face_shade(n[0], n[1], n[2]);
      const uint8_t r = to_byte(box.color.r * shade), g = to_byte(box.color.g * shade),
                    b = to_byte(box.color.b * shade);
      // the corners go round the face along the next axis, then the one after:
      // counter-clockwise from outside on the plus side, so reversed on the minus side
      const int first = (axis + 1) % 3, second = (axis + 2) % 3;
      static constexpr int kRound[4][2] = {{0, 0}, {1, 0}, {1, 1}, {0, 1}};
      for (int m = 0; m < 4; ++m) {
        const int k = side ? m : 3 - m;
        int at[3];
        at[axis] = side, at[first] = kRound[k][0], at[second] = kRound[k][1];
        const auto q = corner(at);
        vertices.push_back({q[0], q[1], q[2], r, g, b, 255});
      }
    }
  }
}

using Matrix = std::array<double, 16>;  // column-major, as GL loads it

Matrix from_rows(const double (&rows)[4][4]) {
  Matrix m;
  for (int row = 0; row < 4; ++row) {
    for (int col = 0; col < 4; ++col) m[col * 4 + row] = rows[row][col];
  }
  return m;
}

// a static box as the culling and ordering see it: its bounding sphere, and its top
struct Place {
  double x, y, z, radius, top;
};

// what a view takes in, to skip the static boxes outside it (they cost vertex work
// even when no pixel of theirs is drawn) and to draw the others nearest first
struct Sight {
  bool perspective = true;
  // perspective: the eye, its axes (right, up, forward), the tangents of half the
  // field of view and the clip distances
  double eye[3] = {}, right[3] = {}, up[3] = {}, forward[3] = {};
  double tan_x = 0, tan_y = 0, near = 0, far = 0;
  // straight down: the rectangle on the floor
  double x0 = 0, y0 = 0, x1 = 0, y1 = 0;

  bool sees(const Place& p) const {
    if (!perspective) {
      return p.x + p.radius >= x0 && p.x - p.radius <= x1 && p.y + p.radius >= y0 && p.y - p.radius <= y1;
    }
    const double d[3] = {p.x - eye[0], p.y - eye[1], p.z - eye[2]};
    const double x = dot(d, right), y = dot(d, up), z = dot(d, forward);
    // the sphere is in front of each of the five planes (or crosses it)
    return z + p.radius > near && z - p.radius < far &&
           std::abs(x) - tan_x * z <= p.radius * std::sqrt(1 + tan_x * tan_x) &&
           std::abs(y) - tan_y * z <= p.radius * std::sqrt(1 + tan_y * tan_y);
  }
  // whether a face turns toward the eye (the others are hidden by the box's own)
  bool faces(const Face& f) const {
    return perspective ? f.nx * eye[0] + f.ny * eye[1] + f.nz * eye[2] > f.offset : f.nz > 0;
  }
  // smaller is drawn earlier: the distance to the eye, or from above the height
  double order(const Place& p) const {
    if (!perspective) return -p.top;
    const double d[3] = {p.x - eye[0], p.y - eye[1], p.z - eye[2]};
    return dot(d, d);
  }
  static double dot(const double* a, const double* b) { return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]; }
};

// the two triangles of each face of box `box` that turns toward the eye
void append_faces(const Sight& sight, const Face* faces, uint32_t box, std::vector<uint32_t>& indices) {
  for (uint32_t f = 0; f < kFacesPerBox; ++f) {
    if (!sight.faces(faces[f])) continue;
    const uint32_t v = (box * kFacesPerBox + f) * kCornersPerFace;
    for (uint32_t k : {0u, 1u, 2u, 0u, 2u, 3u}) indices.push_back(v + k);
  }
}

// the rows of the image are read back from GL's bottom row up; turning the picture
// upside down in clip space makes them come out top row first, with no copy
void flip_vertically(Matrix& projection) {
  for (int col = 0; col < 4; ++col) projection[col * 4 + 1] = -projection[col * 4 + 1];
}

// RGBA to RGB: each pixel's four bytes are written over, the fourth overwritten by
// the next pixel, which compiles to plain 32-bit loads and stores
void drop_alpha(const uint8_t* rgba, size_t pixels, uint8_t* rgb) {
  if (pixels == 0) return;
  for (size_t i = 0; i + 1 < pixels; ++i) std::memcpy(rgb + 3 * i, rgba + 4 * i, 4);
  std::memcpy(rgb + 3 * (pixels - 1), rgba + 4 * (pixels - 1), 3);
}

void check_size(int width, int height) {
  constexpr int kMaxSide = 16384;
  if (width <= 0 || height <= 0 || width > kMaxSide || height > kMaxSide) {
    throw std::invalid_argument("Renderer: size is " + std::to_string(width) + " x " +
                                std::to_string(height) + ", expected each in 1.." + std::to_string(kMaxSide));
  }
}

}  // namespace

// leaves the thread with no context current at the end of a draw, so that the next
// draw may come from another thread
struct ReleaseAtEnd {
  GlContext& context;
  ~ReleaseAtEnd() { context.release(); }
};

struct Renderer::Impl {
  int width, height;
  std::string requested_backend;
  std::unique_ptr<GlContext> context;  // made on the first draw
  Gl gl;
  GLuint framebuffer = 0, color_buffer = 0, depth_buffer = 0, static_buffer = 0;
  std::vector<Vertex> static_vertices;  // kept until uploaded (and for a new context)
  bool static_uploaded = false;
  double static_z_min = std::numeric_limits<double>::infinity();
  double static_z_max = -std::numeric_limits<double>::infinity();
  std::vector<Place> static_places;                       // one for each static box
  std::vector<std::pair<double, uint32_t>> static_order;  // reused from call to call
  std::vector<Face> static_faces;                         // six for each static box
  std::vector<uint32_t> static_indices;                   // reused from call to call
  std::vector<Vertex> dynamic_vertices;                   // reused from call to call
  std::vector<Face> dynamic_faces;                        // reused from call to call
  std::vector<uint32_t> dynamic_indices;                  // reused from call to call
  std::vector<uint8_t> rgba;                              // the pixels read back

  Impl(int w, int h, std::string backend) : width(w), height(h), requested_backend(std::move(backend)) {}

  ~Impl() {
    if (!context) return;
    try {
      context->make_current();
      const GLuint buffers[] = {static_buffer};
      gl.DeleteBuffers(1, buffers);
      gl.DeleteFramebuffers(1, &framebuffer);
      const GLuint renderbuffers[] = {color_buffer, depth_buffer};
      gl.DeleteRenderbuffers(2, renderbuffers);
    } catch (...) {
      // the context goes with its objects anyway
    }
  }

  void check_gl(const char* what) {
    const GLenum error = gl.GetError();
    if (error != GL_NO_ERROR) {
      throw std::runtime_error(std::string("Renderer: GL error 0x") + hex(error) + " " + what + " (" +
                               context->name() + ")");
    }
  }

  static std::string hex(unsigned v) {
    char text[16];
    std::snprintf(text, sizeof text, "%04x", v);
    return text;
  }

  // the context, its functions, the framebuffer object and the fixed state, on the
  // first draw; after that only makes the context current
  void begin() {
    if (context) {
      context->make_current();
    } else {
      context = GlContext::create(width, height, requested_backend);
      try {
        set_up();
      } catch (...) {
        context.reset();  // so that the next draw starts afresh
        throw;
      }
    }
    upload_static();
  }

  void set_up() {
    gl = load_gl(*context);
    static_uploaded = false;
    gl.GenFramebuffers(1, &framebuffer);
    gl.GenRenderbuffers(1, &color_buffer);
    gl.GenRenderbuffers(1, &depth_buffer);
    gl.BindRenderbuffer(GL_RENDERBUFFER, color_buffer);
    gl.RenderbufferStorage(GL_RENDERBUFFER, GL_RGBA8, width, height);
    gl.BindRenderbuffer(GL_RENDERBUFFER, depth_buffer);
    gl.RenderbufferStorage(GL_RENDERBUFFER, GL_DEPTH_COMPONENT24, width, height);
    gl.BindFramebuffer(GL_FRAMEBUFFER, framebuffer);
    gl.FramebufferRenderbuffer(GL_FRAMEBUFFER, GL_COLOR_ATTACHMENT0, GL_RENDERBUFFER, color_buffer);
    gl.FramebufferRenderbuffer(GL_FRAMEBUFFER, GL_DEPTH_ATTACHMENT, GL_RENDERBUFFER, depth_buffer);
    const GLenum status = gl.CheckFramebufferStatus(GL_FRAMEBUFFER);
    if (status != GL_FRAMEBUFFER_COMPLETE) {
      throw std::runtime_error("Renderer: framebuffer of " + std::to_string(width) + " x " +
                               std::to_string(height) + " incomplete (status 0x" + hex(status) + ", " +
                               context->name() + ")");
    }
    gl.ReadBuffer(GL_COLOR_ATTACHMENT0);
    gl.GenBuffers(1, &static_buffer);
    gl.Viewport(0, 0, width, height);
    gl.ClearColor(kClearGrey / 255.0f, kClearGrey / 255.0f, kClearGrey / 255.0f, 1.0f);
    gl.Enable(GL_DEPTH_TEST);
    gl.DepthFunc(GL_LESS);
    gl.ShadeModel(GL_FLAT);  // one colour per triangle, exactly as computed
    // the faces turned away are hidden by the box's others (a camera inside a box sees
    // out of it): draw() leaves them out already, GL's culling catches the ones seen
    // edge-on. The picture is drawn upside down (see flip_vertically), which turns
    // front faces clockwise
    gl.Enable(GL_CULL_FACE);
    gl.CullFace(GL_BACK);
    gl.FrontFace(GL_CW);
    gl.Disable(GL_DITHER);
    gl.Disable(GL_LIGHTING);
    gl.PixelStorei(GL_PACK_ALIGNMENT, 1);  // rows of any width, no padding
    gl.EnableClientState(GL_VERTEX_ARRAY);
    gl.EnableClientState(GL_COLOR_ARRAY);
    check_gl("setting up");
  }

  void upload_static() {
    if (!static_uploaded) {
      gl.BindBuffer(GL_ARRAY_BUFFER, static_buffer);
      gl.BufferData(GL_ARRAY_BUFFER, static_vertices.size() * sizeof(Vertex), static_vertices.data(),
                    GL_STATIC_DRAW);
      gl.BindBuffer(GL_ARRAY_BUFFER, 0);
      check_gl("uploading the static boxes");
      static_uploaded = true;
    }
  }

  // draws the scene and reads it back. Near things go first, so that the depth test
  // spares the rasterizer some of the shading of what they hide: the dynamic boxes
  // (the robot, close to its camera), then the static ones in view from the nearest
  // (or from above, the highest) on.
  void draw(const Matrix& projection, const Matrix& view, const Sight& sight, const std::vector<Box>& dynamic,
            uint8_t* rgb) {
    gl.MatrixMode(GL_PROJECTION);
    gl.LoadMatrixd(projection.data());
    gl.MatrixMode(GL_MODELVIEW);
    gl.LoadMatrixd(view.data());
    gl.Clear(GL_COLOR_BUFFER_BIT | GL_DEPTH_BUFFER_BIT);
    // only the faces turned toward the eye go to GL: llvmpipe would transform and
    // set up the others before culling them
    dynamic_vertices.clear();
    dynamic_faces.clear();
    dynamic_indices.clear();
    for (uint32_t i = 0; i < dynamic.size(); ++i) {
      append_box(dynamic[i], dynamic_vertices, dynamic_faces);
      append_faces(sight, &dynamic_faces[i * kFacesPerBox], i, dynamic_indices);
    }
    if (!dynamic_indices.empty()) {
      gl.VertexPointer(3, GL_FLOAT, sizeof(Vertex), &dynamic_vertices[0].x);
      gl.ColorPointer(4, GL_UNSIGNED_BYTE, sizeof(Vertex), &dynamic_vertices[0].r);
      gl.DrawElements(GL_TRIANGLES, static_cast<GLsizei>(dynamic_indices.size()), GL_UNSIGNED_INT,
                      dynamic_indices.data());
    }
    static_order.clear();
    for (uint32_t i = 0; i < static_places.size(); ++i) {
      if (sight.sees(static_places[i])) static_order.emplace_back(sight.order(static_places[i]), i);
    }
    std::sort(static_order.begin(), static_order.end());
    static_indices.clear();
    for (const auto& [key, i] : static_order) {
      append_faces(sight, &static_faces[i * kFacesPerBox], i, static_indices);
    }
    if (!static_indices.empty()) {
      gl.BindBuffer(GL_ARRAY_BUFFER, static_buffer);
      gl.VertexPointer(3, GL_FLOAT, sizeof(Vertex), reinterpret_cast<const void*>(offsetof(Vertex, x)));
      gl.ColorPointer(4, GL_UNSIGNED_BYTE, sizeof(Vertex),
                      reinterpret_cast<const void*>(offsetof(Vertex, r)));
      gl.DrawElements(GL_TRIANGLES, static_cast<GLsizei>(static_indices.size()), GL_UNSIGNED_INT,
                      static_indices.data());
      gl.BindBuffer(GL_ARRAY_BUFFER, 0);
    }
    // llvmpipe reads RGBA back as a plain copy but RGB through a generic conversion;
    // reading RGBA and dropping alpha here is faster (0.7 against 0.9 ms at 900 x 700)
    rgba.resize(size_t(width) * height * 4);
    gl.ReadPixels(0, 0, width, height, GL_RGBA, GL_UNSIGNED_BYTE, rgba.data());
    check_gl("drawing");
    drop_alpha(rgba.data(), size_t(width) * height, rgb);
  }
};

Renderer::Renderer(int width, int height, std::string backend) {
  check_size(width, height);
  if (backend != "auto" && backend != "osmesa" && backend != "egl") {
    throw std::invalid_argument("Renderer: backend is '" + backend + "', expected auto, osmesa or egl");
  }
  impl_ = std::make_unique<Impl>(width, height, std::move(backend));
}

Renderer::~Renderer() = default;
Renderer::Renderer(Renderer&&) noexcept = default;
Renderer& Renderer::operator=(Renderer&&) noexcept = default;

void Renderer::set_static(const std::vector<Box>& boxes) {
  Impl& d = *impl_;
  d.static_vertices.clear();
  d.static_faces.clear();
  d.static_z_min = std::numeric_limits<double>::infinity();
  d.static_z_max = -std::numeric_limits<double>::infinity();
  d.static_places.clear();
  for (const Box& box : boxes) {
    append_box(box, d.static_vertices, d.static_faces);
    const double top = box.cz + std::abs(box.hz);
    d.static_places.push_back(
        {box.cx, box.cy, box.cz, std::sqrt(box.hx * box.hx + box.hy * box.hy + box.hz * box.hz), top});
    d.static_z_min = std::min(d.static_z_min, box.cz - std::abs(box.hz));
    d.static_z_max = std::max(d.static_z_max, box.cz + std::abs(box.hz));
  }
  d.static_uploaded = false;
}

void Renderer::render(const Camera& camera, const std::vector<Box>& dynamic, uint8_t* rgb) {
  if (!(camera.vertical_fov > 0 && camera.vertical_fov < 3.14159) || !(camera.near > 0) ||
      !(camera.far > camera.near)) {
    throw std::invalid_argument("Renderer: camera has vertical_fov " + std::to_string(camera.vertical_fov) +
                                ", near " + std::to_string(camera.near) + ", far " +
                                std::to_string(camera.far) +
                                ", expected 0 < vertical_fov < pi and 0 < near < far");
  }
  Impl& d = *impl_;
  d.begin();
  const ReleaseAtEnd release{*d.context};

  // the camera's frame in the world: forward f, right r (level), up u = r x f
  Sight sight;
  double *f = sight.forward, *r = sight.right, *u = sight.up, *p = sight.eye;
  const double cy = std::cos(camera.yaw), sy = std::sin(camera.yaw);
  const double cp = std::cos(camera.pitch), sp = std::sin(camera.pitch);
  f[0] = cp * cy, f[1] = cp * sy, f[2] = sp;
  r[0] = sy, r[1] = -cy, r[2] = 0;
  u[0] = r[1] * f[2] - r[2] * f[1], u[1] = r[2] * f[0] - r[0] * f[2], u[2] = r[0] * f[1] - r[1] * f[0];
  p[0] = camera.position.x, p[1] = camera.position.y, p[2] = camera.position.z;
  const double n = camera.near, fa = camera.far;
  sight.tan_y = std::tan(0.5 * camera.vertical_fov);
  sight.tan_x = sight.tan_y * d.width / d.height;
  sight.near = n, sight.far = fa;

  const Matrix view = from_rows({{r[0], r[1], r[2], -Sight::dot(r, p)},
                                 {u[0], u[1], u[2], -Sight::dot(u, p)},
                                 {-f[0], -f[1], -f[2], Sight::dot(f, p)},
                                 {0, 0, 0, 1}});
  Matrix projection = from_rows({{1 / sight.tan_x, 0, 0, 0},
                                 {0, 1 / sight.tan_y, 0, 0},
                                 {0, 0, (fa + n) / (n - fa), 2 * fa * n / (n - fa)},
                                 {0, 0, -1, 0}});
  flip_vertically(projection);
  d.draw(projection, view, sight, dynamic, rgb);
}

void Renderer::render_top_down(double x0, double y0, double x1, double y1, const std::vector<Box>& dynamic,
                               uint8_t* rgb) {
  if (!(x1 > x0) || !(y1 > y0) || !std::isfinite(x1 - x0) || !std::isfinite(y1 - y0)) {
    throw std::invalid_argument("Renderer: top-down rectangle is [" + std::to_string(x0) + ", " +
                                std::to_string(x1) + "] x [" + std::to_string(y0) + ", " +
                                std::to_string(y1) + "], expected x0 < x1 and y0 < y1");
  }
  Impl& d = *impl_;
  d.begin();
  const ReleaseAtEnd release{*d.context};

  // depth spans the boxes' heights (with a margin), so that its precision is not
  // spent on empty air; higher is nearer
  double z_min = d.static_z_min, z_max = d.static_z_max;
  for (const Box& box : dynamic) {
    z_min = std::min(z_min, box.cz - std::abs(box.hz));
    z_max = std::max(z_max, box.cz + std::abs(box.hz));
  }
  if (!(z_max >= z_min)) z_min = z_max = 0;
  z_min -= 1.0;
  z_max += 1.0;
  // glOrtho(x0, x1, y0, y1, -z_max, -z_min) with the world as the eye frame: eye z is
  // world z, so the eye looks down
  Matrix projection = from_rows({{2 / (x1 - x0), 0, 0, -(x1 + x0) / (x1 - x0)},
                                 {0, 2 / (y1 - y0), 0, -(y1 + y0) / (y1 - y0)},
                                 {0, 0, -2 / (z_max - z_min), (z_max + z_min) / (z_max - z_min)},
                                 {0, 0, 0, 1}});
  flip_vertically(projection);
  const Matrix view = from_rows({{1, 0, 0, 0}, {0, 1, 0, 0}, {0, 0, 1, 0}, {0, 0, 0, 1}});
  Sight sight;
  sight.perspective = false;
  sight.x0 = x0, sight.y0 = y0, sight.x1 = x1, sight.y1 = y1;
  d.draw(projection, view, sight, dynamic, rgb);
}

int Renderer::width() const noexcept { return impl_ ? impl_->width : 0; }
int Renderer::height() const noexcept { return impl_ ? impl_->height : 0; }
std::string Renderer::backend() const { return impl_ && impl_->context ? impl_->context->name() : ""; }

}  // namespace mlr::sim
