// Makes a mesh 4^L times larger by L rounds of Loop subdivision (OpenMesh's subdivider) and
// writes it as a binary little-endian PLY (float x y z, uchar count + int indices), the layout of
// the dragon in ../shared/meshes. bench/large_mesh/run.py keeps the results in a cache folder,
// checked by digest; they are never committed.
//
//   ecove_make_large_mesh IN.ply OUT.ply --levels L
#include <chrono>
#include <cstdio>
#include <cstring>
#include <iostream>
#include <string>

#include <CLI/CLI.hpp>
#include <OpenMesh/Core/IO/MeshIO.hh>
#include <OpenMesh/Core/Mesh/TriMesh_ArrayKernelT.hh>
#include <OpenMesh/Tools/Subdivider/Uniform/LoopT.hh>

#include "geometry/mesh_io.hpp"
#include "geometry/write_file_atomically.hpp"

namespace {

using mesh_t = OpenMesh::TriMesh_ArrayKernelT<>;

double seconds_since(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

template <class T> void put(std::string& out, T v) {
  char b[sizeof(T)];
  std::memcpy(b, &v, sizeof(T));
  out.append(b, sizeof(T));
}

} // namespace

int main(int argc, char** argv) {
  CLI::App app{"Loop-subdivides a mesh L times (4^L times the faces) into a binary PLY"};
  std::string in, out;
  unsigned levels = 1;
  app.add_option("in", in, "the mesh to subdivide (.ply, .obj, .off, .stl)")->required();
  app.add_option("out", out, "the PLY to write (atomically)")->required();
  app.add_option("--levels,-l", levels, "rounds of subdivision, 1 to 4")->check(CLI::Range(1, 4));
  CLI11_PARSE(app, argc, argv);
  try {
    auto t0 = std::chrono::steady_clock::now();
    const auto src = ecove::geometry::read_mesh(in);
    mesh_t m;
    std::vector<mesh_t::VertexHandle> vh;
    vh.reserve(src.vertices.size());
    for (const auto& v : src.vertices) vh.push_back(m.add_vertex(mesh_t::Point(float(v.x), float(v.y), float(v.z))));
    std::size_t skipped = 0;
    for (const auto& f : src.faces)
      if (!m.add_face(vh[f[0]], vh[f[1]], vh[f[2]]).is_valid()) ++skipped; // non-manifold: OpenMesh cannot hold it
    std::cerr << "read " << in << ": " << src.faces.size() << " faces (" << skipped << " not manifold, left out) in "
              << seconds_since(t0) << " s\n";
    OpenMesh::Subdivider::Uniform::LoopT<mesh_t> loop;
    loop.attach(m);
    for (unsigned l = 1; l <= levels; ++l) {
      t0 = std::chrono::steady_clock::now();
      loop(1);
      std::cerr << "round " << l << " of " << levels << ": " << m.n_faces() << " faces in " << seconds_since(t0) << " s\n";
    }
    loop.detach();
    t0 = std::chrono::steady_clock::now();
    std::string ply = "ply\nformat binary_little_endian 1.0\ncomment Loop-subdivided " + std::to_string(levels) +
                      " times from " + in.substr(in.find_last_of('/') + 1) + " by ecove_make_large_mesh\nelement vertex " +
                      std::to_string(m.n_vertices()) + "\nproperty float x\nproperty float y\nproperty float z\nelement face " +
                      std::to_string(m.n_faces()) + "\nproperty list uchar int vertex_indices\nend_header\n";
    ply.reserve(ply.size() + m.n_vertices() * 12 + m.n_faces() * 13);
    for (auto v : m.vertices()) {
      const auto& p = m.point(v);
      put(ply, p[0]);
      put(ply, p[1]);
      put(ply, p[2]);
    }
    for (auto f : m.faces()) {
      put(ply, std::uint8_t{3});
      for (auto v : m.fv_range(f)) put(ply, std::int32_t(v.idx()));
    }
    ecove::geometry::write_file_atomically(out, ply);
    std::cerr << "wrote " << out << " (" << ply.size() / 1e6 << " MB) in " << seconds_since(t0) << " s\n";
  } catch (const std::exception& e) {
    std::cerr << "ecove_make_large_mesh: " << e.what() << "\n";
    return 1;
  }
  return 0;
}
