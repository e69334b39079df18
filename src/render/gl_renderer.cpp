#include "render/gl_renderer.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <string>

#define GL_GLEXT_PROTOTYPES
#include <GL/glcorearb.h>

#include <glm/geometric.hpp>
#include <glm/gtc/type_ptr.hpp>

namespace ecove::render {
namespace {

// Throws render_error naming `where` and the GL error if one is pending (uploads that ran out of
// memory, readbacks that failed): the promise of every function that says it throws.
void check_gl(const char* where) {
  const GLenum e = glGetError();
  if (e == GL_NO_ERROR) return;
  while (glGetError() != GL_NO_ERROR) {} // the others are consequences of the first
  const char* name = e == GL_OUT_OF_MEMORY ? "GL_OUT_OF_MEMORY" : e == GL_INVALID_VALUE ? "GL_INVALID_VALUE"
                     : e == GL_INVALID_OPERATION ? "GL_INVALID_OPERATION" : e == GL_INVALID_ENUM ? "GL_INVALID_ENUM"
                                                                                              : nullptr;
  throw render_error(std::string(where) + ": OpenGL error " + (name ? name : std::to_string(e)));
}

// Modes of the fragment shader.
constexpr int mode_shaded = 0, mode_masked = 1, mode_owner = 2;

const char* const vertex_source = R"(#version 450 core
layout(location = 0) in vec3 position;
layout(location = 1) in vec3 normal;
layout(location = 2) in vec3 colour;  // a mesh's own colours (u_coloured), else unused
uniform mat4 u_mvp;
uniform mat4 u_view;
out vec3 v_normal;
out vec3 v_colour;
invariant gl_Position;  // every pass rasterizes a face identically: exact masks rely on it
void main() {
  gl_Position = u_mvp * vec4(position, 1.0);
  v_normal = mat3(u_view) * normal;
  v_colour = colour;
}
)";

// Two fragment programs: reading gl_PrimitiveID costs llvmpipe about 20% of a frame (bunny,
// 1024x768: 78.6 against 63.3 ms), so only the exact-mask owner pass uses it.
const char* const fragment_plain = R"(#version 450 core
in vec3 v_normal;
in vec3 v_colour;
uniform int u_mode;
uniform bool u_coloured;
out vec4 color;
void main() {
  if (u_mode == 1) {
    color = vec4(0.0, 0.0, 0.0, 1.0 / 255.0);  // alpha_masked
    return;
  }
  float light = abs(normalize(v_normal).z);  // headlight, two-sided
  color = vec4((u_coloured ? v_colour : vec3(0.86, 0.80, 0.70)) * (0.18 + 0.82 * light), 1.0);
}
)";
const char* const fragment_owner = R"(#version 450 core
in vec3 v_normal;
in vec3 v_colour;
uniform bool u_coloured;
uniform uint u_agent;
layout(binding = 0) uniform usamplerBuffer u_owner;
out vec4 color;
void main() {
  if (texelFetch(u_owner, gl_PrimitiveID).r != u_agent) {
    color = vec4(0.0, 0.0, 0.0, 1.0 / 255.0);  // alpha_masked
    return;
  }
  float light = abs(normalize(v_normal).z);  // the same shading as fragment_plain
  color = vec4((u_coloured ? v_colour : vec3(0.86, 0.80, 0.70)) * (0.18 + 0.82 * light), 1.0);
}
)";

double ms_since(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
}

GLuint compile(GLenum type, const char* source) {
  const GLuint s = glCreateShader(type);
  glShaderSource(s, 1, &source, nullptr);
  glCompileShader(s);
  GLint ok = 0;
  glGetShaderiv(s, GL_COMPILE_STATUS, &ok);
  if (!ok) {
    char log[2048];
    glGetShaderInfoLog(s, sizeof log, nullptr, log);
    throw render_error(std::string("shader compile failed: ") + log);
  }
  return s;
}

} // namespace

class gl_renderer::triangle_set {
public:
  GLuint vao = 0, vbo = 0, ibo = 0;
  GLsizei count = 0; // indices
  bool own_vertices = false;
  ~triangle_set() {
    if (ibo) glDeleteBuffers(1, &ibo);
    if (own_vertices && vbo) glDeleteBuffers(1, &vbo);
    if (vao) glDeleteVertexArrays(1, &vao);
  }
};

struct gl_renderer::gl_state {
  GLuint fbo = 0, color = 0, depth = 0;
  struct program_info {
    GLuint id = 0;
    GLint u_mvp = -1, u_view = -1, u_mode = -1, u_agent = -1, u_coloured = -1;
  } plain, owner;
  const program_info* active = nullptr;
  GLuint scene_vbo = 0, owner_buffer = 0, owner_texture = 0;
  GLuint colour_vbo = 0; ///< the scene vertices' colours (RGB bytes), 0: none
  std::shared_ptr<triangle_set> scene; // every face, in mesh order
  glm::mat4 mvp{1.0f}, view{1.0f};
  // Cull state is the context's, shared by every renderer on it: each renderer keeps its own
  // and begin() applies it.
  bool cull_back = false, front_ccw = true;
};

gl_renderer::gl_renderer(int width, int height) : width_(width), height_(height), gl_(std::make_unique<gl_state>()) {
  GLint max_rb = 0, max_vp[2] = {0, 0};
  glGetIntegerv(GL_MAX_RENDERBUFFER_SIZE, &max_rb);
  glGetIntegerv(GL_MAX_VIEWPORT_DIMS, max_vp);
  const int limit = std::min({max_rb, max_vp[0], max_vp[1]});
  if (limit <= 0) throw render_error("no current OpenGL context");
  if (width <= 0 || height <= 0 || width > limit || height > limit)
    throw render_error("image size " + std::to_string(width) + "x" + std::to_string(height) +
                       ": each side must be 1 to " + std::to_string(limit) + " (this driver's limit)");
  glGenFramebuffers(1, &gl_->fbo);
  glBindFramebuffer(GL_FRAMEBUFFER, gl_->fbo);
  glGenRenderbuffers(1, &gl_->color);
  glBindRenderbuffer(GL_RENDERBUFFER, gl_->color);
  glRenderbufferStorage(GL_RENDERBUFFER, GL_RGBA8, width, height);
  glFramebufferRenderbuffer(GL_FRAMEBUFFER, GL_COLOR_ATTACHMENT0, GL_RENDERBUFFER, gl_->color);
  glGenRenderbuffers(1, &gl_->depth);
  glBindRenderbuffer(GL_RENDERBUFFER, gl_->depth);
  glRenderbufferStorage(GL_RENDERBUFFER, GL_DEPTH_COMPONENT32F, width, height);
  glFramebufferRenderbuffer(GL_FRAMEBUFFER, GL_DEPTH_ATTACHMENT, GL_RENDERBUFFER, gl_->depth);
  if (glCheckFramebufferStatus(GL_FRAMEBUFFER) != GL_FRAMEBUFFER_COMPLETE)
    throw render_error("framebuffer " + std::to_string(width) + "x" + std::to_string(height) + " incomplete");
  const GLuint vs = compile(GL_VERTEX_SHADER, vertex_source);
  for (auto [info, source] : {std::pair{&gl_->plain, fragment_plain}, std::pair{&gl_->owner, fragment_owner}}) {
    const GLuint fs = compile(GL_FRAGMENT_SHADER, source);
    info->id = glCreateProgram();
    glAttachShader(info->id, vs);
    glAttachShader(info->id, fs);
    glLinkProgram(info->id);
    glDeleteShader(fs);
    GLint ok = 0;
    glGetProgramiv(info->id, GL_LINK_STATUS, &ok);
    if (!ok) throw render_error("shader link failed");
    info->u_mvp = glGetUniformLocation(info->id, "u_mvp");
    info->u_view = glGetUniformLocation(info->id, "u_view");
    info->u_mode = glGetUniformLocation(info->id, "u_mode");
    info->u_agent = glGetUniformLocation(info->id, "u_agent");
    info->u_coloured = glGetUniformLocation(info->id, "u_coloured");
  }
  glDeleteShader(vs);
  glEnable(GL_DEPTH_TEST);
  glDepthFunc(GL_GREATER);                      // reversed depth (camera.hpp): nearer is larger
  glClipControl(GL_LOWER_LEFT, GL_ZERO_TO_ONE); // clip z in [0, w], so window depth = NDC depth
  glDisable(GL_CULL_FACE); // open meshes show their inside
  glDisable(GL_DITHER);
  glDisable(GL_MULTISAMPLE);
  glPixelStorei(GL_PACK_ALIGNMENT, 1);
  glViewport(0, 0, width, height);
}

gl_renderer::~gl_renderer() {
  gl_->scene.reset();
  if (gl_->scene_vbo) glDeleteBuffers(1, &gl_->scene_vbo);
  if (gl_->colour_vbo) glDeleteBuffers(1, &gl_->colour_vbo);
  if (gl_->owner_texture) glDeleteTextures(1, &gl_->owner_texture);
  if (gl_->owner_buffer) glDeleteBuffers(1, &gl_->owner_buffer);
  if (gl_->plain.id) glDeleteProgram(gl_->plain.id);
  if (gl_->owner.id) glDeleteProgram(gl_->owner.id);
  if (gl_->color) glDeleteRenderbuffers(1, &gl_->color);
  if (gl_->depth) glDeleteRenderbuffers(1, &gl_->depth);
  if (gl_->fbo) glDeleteFramebuffers(1, &gl_->fbo);
}

namespace {

// A VAO over an interleaved (position, normal) float buffer, the vertices' colours when
// `colours` (RGB bytes, normalized), and a fresh index buffer.
std::shared_ptr<gl_renderer::triangle_set> make_set(GLuint vbo, const std::vector<std::uint32_t>& indices, bool own,
                                                    GLuint colours = 0) {
  auto s = std::make_shared<gl_renderer::triangle_set>();
  s->vbo = vbo;
  s->own_vertices = own;
  glGenVertexArrays(1, &s->vao);
  glBindVertexArray(s->vao);
  glBindBuffer(GL_ARRAY_BUFFER, vbo);
  glEnableVertexAttribArray(0);
  glVertexAttribPointer(0, 3, GL_FLOAT, GL_FALSE, 6 * sizeof(float), nullptr);
  glEnableVertexAttribArray(1);
  glVertexAttribPointer(1, 3, GL_FLOAT, GL_FALSE, 6 * sizeof(float), reinterpret_cast<void*>(3 * sizeof(float)));
  if (colours) {
    glBindBuffer(GL_ARRAY_BUFFER, colours);
    glEnableVertexAttribArray(2);
    glVertexAttribPointer(2, 3, GL_UNSIGNED_BYTE, GL_TRUE, 3, nullptr);
  }
  glGenBuffers(1, &s->ibo);
  glBindBuffer(GL_ELEMENT_ARRAY_BUFFER, s->ibo);
  glBufferData(GL_ELEMENT_ARRAY_BUFFER, static_cast<GLsizeiptr>(indices.size() * 4), indices.data(), GL_STATIC_DRAW);
  s->count = static_cast<GLsizei>(indices.size());
  glBindVertexArray(0);
  check_gl("uploading triangles");
  return s;
}

} // namespace

std::vector<glm::vec3> smooth_vertex_normals(const geometry::triangle_mesh& mesh) {
  std::vector<glm::dvec3> normal(mesh.vertices.size(), glm::dvec3(0.0));
  for (const auto& t : mesh.faces) {
    const glm::dvec3 n = glm::cross(mesh.vertices[t[1]] - mesh.vertices[t[0]], mesh.vertices[t[2]] - mesh.vertices[t[0]]);
    for (auto v : t) normal[v] += n; // |n| = twice the area: area weighting
  }
  std::vector<glm::vec3> unit(mesh.vertices.size());
  for (std::size_t v = 0; v < mesh.vertices.size(); ++v) {
    const double l = glm::length(normal[v]);
    unit[v] = glm::vec3(l > 0.0 ? normal[v] / l : glm::dvec3(0, 0, 1));
  }
  return unit;
}

void gl_renderer::set_scene(const geometry::triangle_mesh& mesh, const bounding_sphere& bounds) {
  set_scene(mesh, smooth_vertex_normals(mesh), bounds);
}

void gl_renderer::set_scene(const geometry::triangle_mesh& mesh, std::span<const glm::vec3> normals,
                            const bounding_sphere& bounds) {
  if (normals.size() != mesh.vertices.size())
    throw render_error("set_scene: " + std::to_string(normals.size()) + " normals for " +
                       std::to_string(mesh.vertices.size()) + " vertices");
  // glm::dvec3 and glm::vec3 hold their three components and nothing else.
  static_assert(sizeof(glm::dvec3) == 3 * sizeof(double) && sizeof(glm::vec3) == 3 * sizeof(float));
  const bool any = !mesh.vertices.empty();
  const bool coloured = any && mesh.colors.size() == mesh.vertices.size();
  set_vertices(any ? std::span<const double>(&mesh.vertices[0].x, mesh.vertices.size() * 3) : std::span<const double>(),
               any ? std::span<const float>(&normals[0].x, normals.size() * 3) : std::span<const float>(), bounds,
               coloured ? std::span<const std::uint8_t>(mesh.colors[0].data(), mesh.colors.size() * 3) : std::span<const std::uint8_t>());
  std::vector<std::uint32_t> indices(mesh.faces.size() * 3);
  for (std::size_t f = 0; f < mesh.faces.size(); ++f)
    for (int k = 0; k < 3; ++k) indices[3 * f + k] = mesh.faces[f][k];
  gl_->scene = make_set(gl_->scene_vbo, indices, false, gl_->colour_vbo);
  scene_index_ = std::move(indices);
}

void gl_renderer::set_vertices(std::span<const double> positions, std::span<const float> normals, const bounding_sphere& bounds,
                               std::span<const std::uint8_t> colours) {
  if (positions.size() % 3 != 0 || (!normals.empty() && normals.size() != positions.size()) ||
      (!colours.empty() && colours.size() != positions.size()))
    throw render_error("set_vertices: " + std::to_string(positions.size()) + " coordinates, " + std::to_string(normals.size()) +
                       " normal and " + std::to_string(colours.size()) +
                       " colour components (three per vertex each, or no normals or colours)");
  bounds_ = bounds;
  const std::size_t n = positions.size() / 3;
  std::vector<float> data(n * 6);
  for (std::size_t v = 0; v < n; ++v) {
    const glm::dvec3 p = render_space(bounds, glm::dvec3(positions[3 * v], positions[3 * v + 1], positions[3 * v + 2]));
    for (int k = 0; k < 3; ++k) {
      data[6 * v + k] = static_cast<float>(p[k]);
      data[6 * v + 3 + k] = normals.empty() ? (k == 2 ? 1.0f : 0.0f) : normals[3 * v + k];
    }
  }
  gl_->scene.reset();
  scene_index_.clear();
  scene_index_.shrink_to_fit();
  if (gl_->scene_vbo) glDeleteBuffers(1, &gl_->scene_vbo);
  glGenBuffers(1, &gl_->scene_vbo);
  glBindBuffer(GL_ARRAY_BUFFER, gl_->scene_vbo);
  glBufferData(GL_ARRAY_BUFFER, static_cast<GLsizeiptr>(data.size() * 4), data.data(), GL_STATIC_DRAW);
  if (gl_->colour_vbo) glDeleteBuffers(1, &gl_->colour_vbo);
  gl_->colour_vbo = 0;
  if (!colours.empty()) {
    glGenBuffers(1, &gl_->colour_vbo);
    glBindBuffer(GL_ARRAY_BUFFER, gl_->colour_vbo);
    glBufferData(GL_ARRAY_BUFFER, static_cast<GLsizeiptr>(colours.size()), colours.data(), GL_STATIC_DRAW);
  }
  for (const auto* info : {&gl_->plain, &gl_->owner})
    if (info->u_coloured >= 0) glProgramUniform1i(info->id, info->u_coloured, colours.empty() ? 0 : 1);
  check_gl("uploading vertices");
}

std::shared_ptr<gl_renderer::triangle_set> gl_renderer::scene_faces(std::span<const std::uint32_t> faces) {
  if (!gl_->scene) throw render_error("scene_faces before set_scene");
  std::vector<std::uint32_t> indices;
  indices.reserve(faces.size() * 3);
  for (std::uint32_t f : faces)
    for (int k = 0; k < 3; ++k) indices.push_back(scene_index_[3 * static_cast<std::size_t>(f) + k]);
  return make_set(gl_->scene_vbo, indices, false, gl_->colour_vbo);
}

std::shared_ptr<gl_renderer::triangle_set> gl_renderer::scene_triangles(std::span<const std::array<std::uint32_t, 3>> triangles) {
  if (!gl_->scene_vbo) throw render_error("scene_triangles before set_scene or set_vertices");
  std::vector<std::uint32_t> indices;
  indices.reserve(triangles.size() * 3);
  for (const auto& t : triangles) indices.insert(indices.end(), t.begin(), t.end());
  return make_set(gl_->scene_vbo, indices, false, gl_->colour_vbo);
}

std::shared_ptr<gl_renderer::triangle_set> gl_renderer::mask_triangles(const std::vector<glm::dvec3>& vertices,
                                                                        std::span<const std::array<std::uint32_t, 3>> triangles) {
  std::vector<float> data(vertices.size() * 6, 0.0f);
  for (std::size_t v = 0; v < vertices.size(); ++v) {
    const glm::dvec3 p = render_space(bounds_, vertices[v]);
    for (int k = 0; k < 3; ++k) data[6 * v + k] = static_cast<float>(p[k]);
  }
  GLuint vbo = 0;
  glGenBuffers(1, &vbo);
  glBindBuffer(GL_ARRAY_BUFFER, vbo);
  glBufferData(GL_ARRAY_BUFFER, static_cast<GLsizeiptr>(data.size() * 4), data.data(), GL_STATIC_DRAW);
  std::vector<std::uint32_t> indices;
  indices.reserve(triangles.size() * 3);
  for (const auto& t : triangles) indices.insert(indices.end(), t.begin(), t.end());
  return make_set(vbo, indices, true);
}

void gl_renderer::set_cull(bool back, bool front_ccw) {
  gl_->cull_back = back;
  gl_->front_ccw = front_ccw;
}

void gl_renderer::set_owners(std::span<const std::uint32_t> owner_of_face) {
  if (!gl_->owner_buffer) glGenBuffers(1, &gl_->owner_buffer);
  glBindBuffer(GL_TEXTURE_BUFFER, gl_->owner_buffer);
  glBufferData(GL_TEXTURE_BUFFER, static_cast<GLsizeiptr>(owner_of_face.size() * 4), owner_of_face.data(), GL_STATIC_DRAW);
  if (!gl_->owner_texture) glGenTextures(1, &gl_->owner_texture);
  glBindTexture(GL_TEXTURE_BUFFER, gl_->owner_texture);
  glTexBuffer(GL_TEXTURE_BUFFER, GL_R32UI, gl_->owner_buffer);
  check_gl("set_owners");
}

void gl_renderer::begin(const camera& cam, int mode, int agent, bool scissor) {
  timing_.pyramid = 0.0;
  glBindFramebuffer(GL_FRAMEBUFFER, gl_->fbo);
  glViewport(0, 0, width_, height_);
  glDisable(GL_SCISSOR_TEST);
  glClearColor(0.0f, 0.0f, 0.0f, 0.0f);
  glClearDepth(0.0); // the far plane
  glClear(GL_COLOR_BUFFER_BIT | GL_DEPTH_BUFFER_BIT);
  if (scissor && scissor_) {
    const pixel_rect& r = *scissor_;
    glEnable(GL_SCISSOR_TEST);
    glScissor(r.x0, height_ - r.y1, std::max(0, r.x1 - r.x0), std::max(0, r.y1 - r.y0)); // GL counts rows from the bottom
  }
  if (gl_->cull_back) {
    glEnable(GL_CULL_FACE);
    glCullFace(GL_BACK);
  } else {
    glDisable(GL_CULL_FACE); // open meshes show their inside
  }
  glFrontFace(gl_->front_ccw ? GL_CCW : GL_CW);
  gl_->active = mode == mode_owner ? &gl_->owner : &gl_->plain;
  glUseProgram(gl_->active->id);
  const glm::mat4 mvp = cam.projection * cam.view;
  glUniformMatrix4fv(gl_->active->u_mvp, 1, GL_FALSE, glm::value_ptr(mvp));
  glUniformMatrix4fv(gl_->active->u_view, 1, GL_FALSE, glm::value_ptr(cam.view));
  if (gl_->active->u_mode >= 0) glUniform1i(gl_->active->u_mode, mode);
  if (gl_->active->u_agent >= 0) glUniform1ui(gl_->active->u_agent, static_cast<GLuint>(agent));
  glActiveTexture(GL_TEXTURE0);
  glBindTexture(GL_TEXTURE_BUFFER, gl_->owner_texture);
}

namespace {
std::size_t draw(const gl_renderer::triangle_set& s) {
  glBindVertexArray(s.vao);
  glDrawElements(GL_TRIANGLES, s.count, GL_UNSIGNED_INT, nullptr);
  return static_cast<std::size_t>(s.count) / 3;
}

/// One multi-draw of the ranges, neighbours merged; returns the triangles submitted.
std::size_t draw(const gl_renderer::triangle_set& s, std::span<const gl_renderer::triangle_range> ranges) {
  std::vector<GLsizei> counts;
  std::vector<const void*> offsets;
  std::uint32_t end = UINT32_MAX;
  std::size_t triangles = 0;
  for (const auto& r : ranges) {
    if (r.count == 0) continue;
    triangles += r.count;
    if (r.first == end) {
      counts.back() += static_cast<GLsizei>(3 * r.count);
    } else {
      counts.push_back(static_cast<GLsizei>(3 * r.count));
      offsets.push_back(reinterpret_cast<const void*>(std::uintptr_t{r.first} * 3 * sizeof(std::uint32_t)));
    }
    end = r.first + r.count;
  }
  if (counts.empty()) return 0;
  glBindVertexArray(s.vao);
  glMultiDrawElements(GL_TRIANGLES, counts.data(), GL_UNSIGNED_INT, offsets.data(), static_cast<GLsizei>(counts.size()));
  return triangles;
}
} // namespace

rgba_image gl_renderer::read_color() {
  rgba_image img{width_, height_, std::vector<std::uint8_t>(static_cast<std::size_t>(width_) * height_ * 4)};
  const auto t0 = std::chrono::steady_clock::now();
  glReadPixels(0, 0, width_, height_, GL_RGBA, GL_UNSIGNED_BYTE, img.pixels.data());
  check_gl("reading the color back");
  // GL's row 0 is the bottom.
  const std::size_t row = static_cast<std::size_t>(width_) * 4;
  std::vector<std::uint8_t> tmp(row);
  for (int y = 0; y < height_ / 2; ++y) {
    std::uint8_t* a = img.pixels.data() + y * row;
    std::uint8_t* b = img.pixels.data() + (height_ - 1 - y) * row;
    std::copy(a, a + row, tmp.data());
    std::copy(b, b + row, a);
    std::copy(tmp.data(), tmp.data() + row, b);
  }
  timing_.readback = ms_since(t0);
  return img;
}

rgba_image gl_renderer::render_reference(const camera& cam) {
  if (!gl_->scene) throw render_error("render before set_scene");
  const auto t0 = std::chrono::steady_clock::now();
  begin(cam, mode_shaded, 0);
  timing_.triangles = draw(*gl_->scene);
  glFinish();
  timing_.draw = ms_since(t0);
  return read_color();
}

rgba_image gl_renderer::render_agent_exact(const camera& cam, std::uint32_t agent) {
  if (!gl_->scene || !gl_->owner_texture) throw render_error("render_agent_exact needs set_scene and set_owners");
  const auto t0 = std::chrono::steady_clock::now();
  begin(cam, mode_owner, static_cast<int>(agent), true);
  timing_.triangles = draw(*gl_->scene);
  glFinish();
  timing_.draw = ms_since(t0);
  return read_color();
}

rgba_image gl_renderer::render_agent(const camera& cam, const triangle_set& own, const triangle_set* masks) {
  const auto t0 = std::chrono::steady_clock::now();
  begin(cam, mode_shaded, 0, true);
  timing_.triangles = draw(own);
  if (masks) {
    glUniform1i(gl_->active->u_mode, mode_masked);
    timing_.triangles += draw(*masks);
  }
  glFinish();
  timing_.draw = ms_since(t0);
  return read_color();
}

rgba_image gl_renderer::render_agent(const camera& cam, const triangle_set& own, std::span<const triangle_range> own_ranges,
                                      const triangle_set* masks, const mask_chooser& choose_masks, int tile) {
  const auto t0 = std::chrono::steady_clock::now();
  begin(cam, mode_shaded, 0, true);
  timing_.triangles = draw(own, own_ranges);
  if (masks) {
    depth_tiles tiles;
    if (tile > 0) {
      // The own pass's depth inside the scissor rectangle (nothing was drawn outside it), read
      // back and reduced to the farthest (smallest reversed) own depth per tile.
      tiles.tile = tile;
      tiles.columns = (width_ + tile - 1) / tile;
      tiles.rows = (height_ + tile - 1) / tile;
      tiles.far_depth.assign(static_cast<std::size_t>(tiles.columns) * tiles.rows, depth_tiles::none);
      pixel_rect r = scissor_ ? *scissor_ : pixel_rect{0, 0, width_, height_};
      r = intersect(r, {0, 0, width_, height_});
      if (!r.empty()) {
        const int w = r.x1 - r.x0, h = r.y1 - r.y0;
        std::vector<float> depth(static_cast<std::size_t>(w) * h);
        glReadPixels(r.x0, height_ - r.y1, w, h, GL_DEPTH_COMPONENT, GL_FLOAT, depth.data()); // GL rows from the bottom
        for (int j = 0; j < h; ++j) {
          const int y = r.y1 - 1 - j; // image row, from the top
          float* row = tiles.far_depth.data() + static_cast<std::size_t>(y / tile) * tiles.columns;
          const float* in = depth.data() + static_cast<std::size_t>(j) * w;
          for (int i = 0; i < w; ++i)
            if (in[i] > 0.0f) row[(r.x0 + i) / tile] = std::min(row[(r.x0 + i) / tile], in[i]);
        }
      }
    }
    const auto ranges = choose_masks(tile > 0 ? &tiles : nullptr);
    glUniform1i(gl_->active->u_mode, mode_masked);
    timing_.triangles += draw(*masks, ranges);
  }
  glFinish();
  timing_.draw = ms_since(t0);
  return read_color();
}

depth_pyramid gl_renderer::read_pyramid(bool scissor) {
  const auto t0 = std::chrono::steady_clock::now();
  pixel_rect r = scissor && scissor_ ? *scissor_ : pixel_rect{0, 0, width_, height_};
  r = intersect(r, {0, 0, width_, height_});
  std::vector<float> depth;
  if (!r.empty()) {
    depth.resize(static_cast<std::size_t>(r.x1 - r.x0) * (r.y1 - r.y0));
    glReadPixels(r.x0, height_ - r.y1, r.x1 - r.x0, r.y1 - r.y0, GL_DEPTH_COMPONENT, GL_FLOAT, depth.data()); // GL rows from the bottom
    check_gl("reading the first pass's depth back");
  } else {
    r = {};
  }
  depth_pyramid p(width_, height_, r, depth);
  timing_.pyramid = ms_since(t0);
  return p;
}

rgba_image gl_renderer::render_agent_two_pass(const camera& cam, const triangle_set& own, std::span<const triangle_range> own_first,
                                              const triangle_set* masks, std::span<const triangle_range> masks_first,
                                              const second_chooser& second) {
  const auto t0 = std::chrono::steady_clock::now();
  begin(cam, mode_shaded, 0, true);
  timing_.triangles = draw(own, own_first);
  if (masks) {
    glUniform1i(gl_->active->u_mode, mode_masked);
    timing_.triangles += draw(*masks, masks_first);
  }
  const second_pass more = second(read_pyramid(true));
  glUniform1i(gl_->active->u_mode, mode_shaded);
  timing_.triangles += draw(own, more.own);
  if (masks) {
    glUniform1i(gl_->active->u_mode, mode_masked);
    timing_.triangles += draw(*masks, more.masks);
  }
  glFinish();
  timing_.draw = ms_since(t0);
  return read_color();
}

rgba_image gl_renderer::render_with_depth_two_pass(const camera& cam, const triangle_set& faces,
                                                   std::span<const triangle_range> first, const second_chooser& second,
                                                   depth_image& depth) {
  const auto t0 = std::chrono::steady_clock::now();
  begin(cam, mode_shaded, 0);
  timing_.triangles = draw(faces, first);
  const second_pass more = second(read_pyramid(false));
  timing_.triangles += draw(faces, more.own);
  return finish_with_depth(t0, depth);
}

rgba_image gl_renderer::finish_with_depth(std::chrono::steady_clock::time_point t0, depth_image& depth) {
  glFinish();
  timing_.draw = ms_since(t0);
  rgba_image color = read_color();
  const auto t1 = std::chrono::steady_clock::now();
  read_depth(depth);
  timing_.readback += ms_since(t1);
  return color;
}

std::vector<std::uint8_t> gl_renderer::ranges_showing(const triangle_set& s, std::span<const triangle_range> ranges) {
  std::vector<std::uint8_t> out(ranges.size(), 0);
  if (ranges.empty()) return out;
  std::vector<GLuint> queries(ranges.size());
  glGenQueries(static_cast<GLsizei>(queries.size()), queries.data());
  glColorMask(GL_FALSE, GL_FALSE, GL_FALSE, GL_FALSE);
  glDepthMask(GL_FALSE);
  glDepthFunc(GL_GEQUAL); // reversed depth: the fragment that wrote the pixel passes
  glBindVertexArray(s.vao);
  for (std::size_t i = 0; i < ranges.size(); ++i) {
    glBeginQuery(GL_ANY_SAMPLES_PASSED, queries[i]);
    glDrawElements(GL_TRIANGLES, static_cast<GLsizei>(3 * ranges[i].count), GL_UNSIGNED_INT,
                   reinterpret_cast<const void*>(std::uintptr_t{ranges[i].first} * 3 * sizeof(std::uint32_t)));
    glEndQuery(GL_ANY_SAMPLES_PASSED);
  }
  for (std::size_t i = 0; i < ranges.size(); ++i) {
    GLuint passed = 0;
    glGetQueryObjectuiv(queries[i], GL_QUERY_RESULT, &passed);
    out[i] = passed != 0;
  }
  glDeleteQueries(static_cast<GLsizei>(queries.size()), queries.data());
  glDepthFunc(GL_GREATER);
  glDepthMask(GL_TRUE);
  glColorMask(GL_TRUE, GL_TRUE, GL_TRUE, GL_TRUE);
  check_gl("ranges_showing");
  return out;
}

void gl_renderer::read_depth(depth_image& depth) {
  depth.width = width_;
  depth.height = height_;
  depth.depth.resize(static_cast<std::size_t>(width_) * height_);
  glReadPixels(0, 0, width_, height_, GL_DEPTH_COMPONENT, GL_FLOAT, depth.depth.data());
  check_gl("reading the depth back");
  const std::size_t row = static_cast<std::size_t>(width_);
  for (int y = 0; y < height_ / 2; ++y)
    std::swap_ranges(depth.depth.begin() + y * row, depth.depth.begin() + (y + 1) * row,
                     depth.depth.begin() + (height_ - 1 - y) * row);
}

rgba_image gl_renderer::render_with_depth(const camera& cam, const triangle_set& faces, depth_image& depth) {
  const triangle_range all{0, static_cast<std::uint32_t>(faces.count / 3)};
  return render_with_depth(cam, faces, std::span<const triangle_range>(&all, 1), depth);
}

rgba_image gl_renderer::render_with_depth(const camera& cam, const triangle_set& faces, std::span<const triangle_range> ranges,
                                          depth_image& depth) {
  const auto t0 = std::chrono::steady_clock::now();
  begin(cam, mode_shaded, 0);
  timing_.triangles = draw(faces, ranges);
  return finish_with_depth(t0, depth);
}

std::vector<double> gl_renderer::time_face_groups(const camera& cam, std::span<const std::uint32_t> group_of_face,
                                                  std::size_t groups, double* wall_ms) {
  if (!gl_->scene) throw render_error("time_face_groups before set_scene");
  if (group_of_face.size() * 3 != scene_index_.size()) throw render_error("time_face_groups: one group per face");
  const auto t0 = std::chrono::steady_clock::now();
  // Faces sorted by group into one index buffer; each group is one contiguous range.
  std::vector<std::size_t> first(groups + 1, 0);
  for (auto g : group_of_face) ++first[g + 1];
  for (std::size_t g = 0; g < groups; ++g) first[g + 1] += first[g];
  std::vector<std::uint32_t> faces(group_of_face.size());
  std::vector<std::size_t> cursor(first.begin(), first.end() - 1);
  for (std::uint32_t f = 0; f < group_of_face.size(); ++f) faces[cursor[group_of_face[f]]++] = f;
  const auto set = scene_faces(faces);
  std::vector<double> ms(groups);
  begin(cam, mode_shaded, 0);
  glBindVertexArray(set->vao);
  const auto* renderer = reinterpret_cast<const char*>(glGetString(GL_RENDERER));
  if (renderer && std::string(renderer).find("llvmpipe") != std::string::npos) {
    // llvmpipe's GL_TIME_ELAPSED adds up its threads' queued work (its per-fragment sums came
    // out 10-100x the wall time here), so time each draw on the CPU, finished.
    glFinish();
    for (std::size_t g = 0; g < groups; ++g) {
      const auto d0 = std::chrono::steady_clock::now();
      glDrawElements(GL_TRIANGLES, static_cast<GLsizei>(3 * (first[g + 1] - first[g])), GL_UNSIGNED_INT,
                     reinterpret_cast<void*>(3 * first[g] * sizeof(std::uint32_t)));
      glFinish();
      ms[g] = ms_since(d0);
    }
    if (wall_ms) *wall_ms = ms_since(t0);
    return ms;
  }
  std::vector<GLuint> queries(groups);
  glGenQueries(static_cast<GLsizei>(groups), queries.data());
  for (std::size_t g = 0; g < groups; ++g) {
    glBeginQuery(GL_TIME_ELAPSED, queries[g]);
    glDrawElements(GL_TRIANGLES, static_cast<GLsizei>(3 * (first[g + 1] - first[g])), GL_UNSIGNED_INT,
                   reinterpret_cast<void*>(3 * first[g] * sizeof(std::uint32_t)));
    glEndQuery(GL_TIME_ELAPSED);
  }
  glFinish();
  for (std::size_t g = 0; g < groups; ++g) {
    GLuint64 ns = 0;
    glGetQueryObjectui64v(queries[g], GL_QUERY_RESULT, &ns);
    ms[g] = static_cast<double>(ns) * 1e-6;
  }
  glDeleteQueries(static_cast<GLsizei>(groups), queries.data());
  if (wall_ms) *wall_ms = ms_since(t0);
  return ms;
}

} // namespace ecove::render
