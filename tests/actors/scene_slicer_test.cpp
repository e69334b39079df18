#include <catch2/catch.hpp>

#include <algorithm>
#include <set>
#include <tuple>

#include <glm/geometric.hpp>
#include <glm/matrix.hpp>

#include "actors/ring_change.hpp"
#include "actors/scene_slicer.hpp"
#include "actors/view_schedule.hpp"
#include "geometry/choose_owner_sets.hpp"
#include "geometry/gaea_sphere_mesh.hpp"
#include "render/gl_renderer.hpp"
#include "test_meshes.hpp"

using namespace ecove::actors;

namespace {

cluster_config config_for(const std::string& mode, const std::string& masks, const std::string& owners) {
  cluster_config c;
  c.mesh = "bunny.ply";
  c.mode = ecove::parse_enum<render_mode>(mode);
  c.masks = ecove::parse_enum<mask_mode>(masks);
  // owners: camp or slices (jigsaw), or random (classic's split; slices sets both).
  c.owners = owners == "random" ? owner_mode::camp : ecove::parse_enum<owner_mode>(owners);
  c.split = owners == "slices" ? split_mode::slices : split_mode::random;
  return c;
}

// Every face of the block, as the three corner positions, against the mesh's own.
void check_block_faces(const scene& s, const face_block& b) {
  REQUIRE(b.triangles.size() == 3 * b.face_ids.size());
  REQUIRE(std::is_sorted(b.face_ids.begin(), b.face_ids.end()));
  for (std::size_t f = 0; f < b.face_ids.size(); f += 97)
    for (int k = 0; k < 3; ++k) {
      const auto& v = s.mesh.vertices[s.mesh.faces[b.face_ids[f]][k]];
      const std::size_t l = b.triangles[3 * f + k];
      REQUIRE(b.positions[3 * l] == v.x);
      REQUIRE(b.positions[3 * l + 1] == v.y);
      REQUIRE(b.positions[3 * l + 2] == v.z);
      if (!b.normals.empty()) REQUIRE(b.normals[3 * l] == s.normals[s.mesh.faces[b.face_ids[f]][k]].x);
    }
}

} // namespace

TEST_CASE("scene slicer: owner sets split the faces, each peer gets its faces and everyone else's masks",
          "[actors]") {
  if (!ecove::testing::need_mesh("bunny.ply", "the data server's slicing is checked on a real mesh")) return;
  const auto base = config_for("jigsaw", "flattened", "camp");
  const scene s = load_scene(base);
  for (const auto& [mode, masks, owners] : std::vector<std::tuple<std::string, std::string, std::string>>{
           {"jigsaw", "flattened", "camp"}, {"jigsaw", "exact", "slices"}, {"classic", "flattened", "random"}}) {
    const auto c = config_for(mode, masks, owners);
    for (std::uint32_t P : {1u, 3u, 4u}) {
      INFO(mode << " " << masks << " " << owners << " P = " << P);
      const auto plan = plan_owners(s, c, P);
      REQUIRE(plan.faces_of.size() == P);
      std::vector<int> seen(s.mesh.faces.size(), 0);
      for (const auto& faces : plan.faces_of)
        for (auto f : faces) ++seen[f];
      CHECK(std::all_of(seen.begin(), seen.end(), [](int n) { return n == 1; }));
      std::set<std::uint64_t> digests(plan.digests.begin(), plan.digests.end());
      CHECK(digests.size() == P);
      const auto proxies = build_proxies(s, c, plan);
      for (std::uint32_t p = 0; p < P; ++p) {
        const auto part = make_scene_part(s, c, plan, p, refs_of(proxies));
        CHECK(part.own.face_ids == plan.faces_of[p]);
        check_block_faces(s, part.own);
        if (mode == "classic") {
          CHECK(part.masks.triangles.empty());
          CHECK(part.exact_masks.face_ids.empty());
        } else if (masks == "exact") {
          // The complement, exactly.
          CHECK(part.own.face_ids.size() + part.exact_masks.face_ids.size() == s.mesh.faces.size());
          check_block_faces(s, part.exact_masks);
          CHECK(part.exact_masks.normals.empty());
        } else {
          std::size_t expected = 0;
          for (std::uint32_t q = 0; q < P; ++q)
            if (q != p)
              for (auto k : plan.fragments_of[q]) expected += s.data.fragments[k].mask.size();
          CHECK(part.masks.triangles.size() == 3 * expected);
          // Each node holds less than the whole mesh once there are several.
          if (P >= 3) CHECK(block_bytes(part.own) + block_bytes(part.masks) < whole_mesh_bytes(s));
        }
      }
    }
  }
}

namespace {

std::vector<std::uint32_t> owner_of(const owner_plan& plan, std::size_t fragments) {
  std::vector<std::uint32_t> out(fragments, UINT32_MAX);
  for (std::uint32_t p = 0; p < plan.fragments_of.size(); ++p)
    for (auto k : plan.fragments_of[p]) {
      REQUIRE(out[k] == UINT32_MAX); // each fragment in one set
      out[k] = p;
    }
  for (auto o : out) REQUIRE(o != UINT32_MAX); // and every fragment in one
  return out;
}

std::size_t max_faces(const owner_plan& plan) {
  std::size_t m = 0;
  for (const auto& f : plan.faces_of) m = std::max(m, f.size());
  return m;
}

} // namespace

TEST_CASE("scene slicer: a join or a takeover re-plans incrementally, keeping peers' sets",
          "[actors][camp]") {
  if (!ecove::testing::need_mesh("bunny.ply", "CAMP's incremental re-plan is checked on a real mesh")) return;
  const auto c = config_for("jigsaw", "flattened", "camp");
  const scene s = load_scene(c);
  const std::size_t n = s.data.fragments.size();
  const owner_plan three = plan_owners(s, c, 3);
  const auto before = owner_of(three, n);

  // A node joins as the fourth peer.
  const owner_plan joined = replan_owners(s, c, three, 4);
  REQUIRE(joined.fragments_of.size() == 4);
  const auto after_join = owner_of(joined, n);
  for (const auto& f : joined.fragments_of) CHECK_FALSE(f.empty());
  const std::size_t moved_incremental = ecove::geometry::fragments_moved(before, after_join, 4);
  // Positions are kept (old peers keep their labels): what the data server moves is the
  // positional count. Matching the labels at best (done here) can only lower it; the rebalance
  // may trade between old peers, so the two need not be equal (868 and 765 on the bunny from the
  // zoomed-to-fit first view, equal from the closer one before it).
  CHECK(fragments_moved(three, joined) >= moved_incremental);
  CHECK(fragments_moved(three, joined) < n / 2);
  // Not every join moves fewer fragments than the best-matched fresh plan (on the bunny 3 of the
  // 5 joins 2->3 .. 6->7 do), but together they move fewer, at a comparable largest set.
  std::size_t total_incremental = 0, total_fresh = 0;
  for (std::uint32_t P = 2; P <= 6; ++P) {
    const owner_plan b = plan_owners(s, c, P);
    const auto inc = replan_owners(s, c, b, P + 1);
    const auto fr = plan_owners(s, c, P + 1);
    total_incremental += ecove::geometry::fragments_moved(owner_of(b, n), owner_of(inc, n), P + 1);
    total_fresh += ecove::geometry::fragments_moved(owner_of(b, n), owner_of(fr, n), P + 1);
    CHECK(max_faces(inc) <= max_faces(fr) * 5 / 4);
  }
  INFO("fragments moved by joins 2->3 .. 6->7: incremental " << total_incremental << ", fresh " << total_fresh);
  CHECK(total_incremental < total_fresh);
  CHECK(std::set<std::uint64_t>(joined.digests.begin(), joined.digests.end()).size() == 4);

  // Peer 1 died and peer 0 took its set over: the rebalance spreads the doubled load again.
  std::vector<std::uint8_t> alive{1, 0, 1};
  const owner_plan taken = plan_after_takeover(three, plan_takeover(alive, true));
  REQUIRE(taken.fragments_of.size() == 2);
  const owner_plan rebalanced = replan_owners(s, c, taken, 2);
  owner_of(rebalanced, n);
  CHECK(max_faces(rebalanced) < max_faces(taken));
  CHECK(fragments_moved(taken, rebalanced) > 0);
  CHECK(fragments_moved(taken, rebalanced) < n / 2);

  // Classic mode has nothing to keep: a fresh plan.
  const auto cl = config_for("classic", "flattened", "random");
  CHECK(replan_owners(s, cl, plan_owners(s, cl, 3), 4).faces_of == plan_owners(s, cl, 4).faces_of);
}

namespace {

ecove::geometry::mesh_closure closure_of(std::size_t boundary, std::size_t unpaired, double volume) {
  ecove::geometry::mesh_closure c;
  c.boundary_edges = boundary;
  c.unpaired_edges = unpaired;
  c.signed_volume = volume;
  return c;
}

// A scene held by hand: a Gaea-8 sphere (closed, outward), or its mirror winding.
scene sphere_scene(bool inward) {
  scene s;
  s.name = "gaea-sphere:8";
  s.mesh = ecove::geometry::gaea_sphere_mesh(8);
  if (inward)
    for (auto& f : s.mesh.faces) std::swap(f[1], f[2]);
  s.bounds = ecove::render::bounds_of(s.mesh);
  s.normals = ecove::render::smooth_vertex_normals(s.mesh);
  s.closure = ecove::geometry::measure_closure(s.mesh);
  return s;
}

} // namespace

TEST_CASE("choose_cull: auto culls closed meshes only, back warns on open ones, none never culls", "[actors]") {
  const auto closed_out = closure_of(0, 0, 4.1), closed_in = closure_of(0, 0, -4.1);
  const auto open_out = closure_of(223, 223, 0.0006), shuffled = closure_of(0, 18, 1.0);
  {
    const auto c = choose_cull(cull_mode::automatic, closed_out);
    CHECK(c.back);
    CHECK(c.front_ccw);
    CHECK_THAT(c.note, !Catch::Contains("warning"));
  }
  {
    const auto c = choose_cull(cull_mode::automatic, closed_in);
    CHECK(c.back);
    CHECK_FALSE(c.front_ccw); // the mesh winds inward
  }
  for (const auto& open : {open_out, shuffled}) {
    INFO("boundary " << open.boundary_edges << ", unpaired " << open.unpaired_edges);
    const auto a = choose_cull(cull_mode::automatic, open);
    CHECK_FALSE(a.back);
    CHECK_THAT(a.note, !Catch::Contains("warning"));
    const auto b = choose_cull(cull_mode::back, open);
    CHECK(b.back);
    CHECK_THAT(b.note, Catch::Contains("warning"));
    CHECK_THAT(b.note, Catch::Contains(std::to_string(open.unpaired_edges) + " unpaired"));
    const auto n = choose_cull(cull_mode::none, open);
    CHECK_FALSE(n.back);
  }
  {
    const auto b = choose_cull(cull_mode::back, closed_out);
    CHECK(b.back);
    CHECK(b.front_ccw);
    CHECK(b.note.empty()); // nothing to warn about
    const auto bi = choose_cull(cull_mode::back, closed_in);
    CHECK(bi.back);
    CHECK_FALSE(bi.front_ccw);
  }
  for (const auto& c : {closed_out, closed_in}) {
    const auto n = choose_cull(cull_mode::none, c);
    CHECK_FALSE(n.back);
    CHECK(n.note.empty());
  }
  CHECK_FALSE(choose_cull(cull_mode::none, closed_in).front_ccw);
  CHECK(choose_cull(cull_mode::none, closed_out).front_ccw);
}

TEST_CASE("choose_cull: measured closures of real meshes", "[actors]") {
  for (auto [name, back] : {std::pair{"bunny.ply", false}, {"cube_shuffled.off", false}, {"two_triangles.off", false},
                            {"armadillo.off", true}, {"horse.ply", true}}) {
    INFO(name);
    const auto* m = ecove::testing::need_mesh(name, "render.cull = auto on real meshes");
    REQUIRE(m != nullptr);
    const auto closure = ecove::geometry::measure_closure(*m);
    const auto c = choose_cull(cull_mode::automatic, closure);
    CHECK(c.back == back);
    CHECK(c.front_ccw == (closure.signed_volume >= 0.0));
  }
  // horse.ply winds inward (negative volume): culled, with clockwise fronts.
  const auto* horse = ecove::testing::need_mesh("horse.ply", "an inward-wound closed mesh");
  REQUIRE(horse != nullptr);
  CHECK_FALSE(choose_cull(cull_mode::automatic, ecove::geometry::measure_closure(*horse)).front_ccw);
}

TEST_CASE("complement_block: the complement mask as sent, one surface, with the config's options", "[actors]") {
  const scene s = sphere_scene(false);
  std::vector<std::uint32_t> faces;
  std::vector<std::uint8_t> owned(s.mesh.faces.size(), 0);
  for (std::uint32_t f = 0; f < s.mesh.faces.size(); ++f)
    if (s.mesh.vertices[s.mesh.faces[f][0]].y < 0.0) {
      faces.push_back(f);
      owned[f] = 1;
    }
  REQUIRE(faces.size() > 100);
  for (const char* with : {"meshopt", "openmesh"})
    for (auto [budget, error] : {std::pair{0.1, 8.0}, {0.5, 0.0}}) {
      INFO(with << " budget " << budget << " error " << error << " px");
      cluster_config c;
      c.mask_budget = budget;
      c.mask_error = error;
      c.mask_exact_faces = 0; // a sphere this small would keep exact masks
      c.mask_simplifier = ecove::parse_enum<ecove::geometry::mask_simplifier>(with);
      ecove::geometry::complement_mask report;
      const auto b = complement_block(s, c, faces, &report);
      ecove::geometry::complement_options o;
      o.budget = budget;
      o.error = mask_error_fraction(s.bounds, ecove::geometry::frame_of(s.mesh).extent, c);
      o.with = ecove::parse_enum<ecove::geometry::mask_simplifier>(with);
      const auto m = ecove::geometry::build_complement_mask(s.mesh, owned, o);
      REQUIRE(b.positions.size() == 3 * m.vertices.size());
      REQUIRE(b.triangles.size() == 3 * m.triangles.size());
      std::size_t differ = 0;
      for (std::size_t v = 0; v < m.vertices.size(); ++v)
        for (int k = 0; k < 3; ++k) differ += b.positions[3 * v + k] != m.vertices[v][k];
      for (std::size_t t = 0; t < m.triangles.size(); ++t)
        for (int k = 0; k < 3; ++k) differ += b.triangles[3 * t + k] != m.triangles[t][k];
      CHECK(differ == 0);
      CHECK(b.offsets == std::vector<std::uint32_t>{0, static_cast<std::uint32_t>(m.triangles.size())});
      CHECK(b.fragments.empty());
      // The report: the simplifier's figures, without the geometry.
      CHECK(report.vertices.empty());
      CHECK(report.triangles.empty());
      CHECK(report.source_triangles == s.mesh.faces.size() - faces.size());
      CHECK(report.border_vertices == m.border_vertices);
      CHECK(report.simplified == m.simplified);
      CHECK(complement_note(report, 3, c).empty() == m.simplified);
    }
  cluster_config bad;
  bad.mask_budget = 0.0;
  CHECK_THROWS_WITH(complement_block(s, bad, faces), Catch::Contains("mask_budget"));
  // Every face owned: an empty surface, offsets {0, 0}.
  std::vector<std::uint32_t> all(s.mesh.faces.size());
  for (std::uint32_t f = 0; f < all.size(); ++f) all[f] = f;
  const auto none = complement_block(s, cluster_config{}, all);
  CHECK(none.triangles.empty());
  CHECK(none.positions.empty());
  CHECK(none.offsets == std::vector<std::uint32_t>{0, 0});
}

TEST_CASE("mask_error_fraction: scene.mask_error's pixels, measured by projecting at the model's nearest point", "[actors]") {
  // A model anywhere, of any size: its nearest point to the home view's eye and a point the
  // fraction's distance beside it, projected with the run's camera, lie mask_error pixels apart.
  const ecove::render::bounding_sphere b{{5.0, -2.0, 1.0}, 0.25};
  const double extent = 0.4; // the box's longest side, in the model's units
  for (const double pixels : {0.5, 2.0})
    for (const auto [w, h, fov, distance] : {std::tuple{640, 480, 40.0, 0.0}, {1920, 1080, 60.0, 5.0}, {300, 900, 20.0, 0.0}}) {
      cluster_config c;
      c.mask_error = pixels;
      c.width = w;
      c.height = h;
      c.fov = fov;
      c.distance = distance;
      INFO(pixels << " px, " << w << "x" << h << ", fov " << fov << ", distance " << distance);
      const double f = mask_error_fraction(b, extent, c);
      const view_spec home = home_view(c);
      const auto cam = ecove::render::orbit_camera(b, home.yaw, home.pitch, double(w) / h, home.distance, c.lens());
      const glm::dmat4 vp = glm::dmat4(cam.projection) * glm::dmat4(cam.view);
      const glm::dvec3 eye = glm::dvec3(glm::inverse(glm::dmat4(cam.view)) * glm::dvec4(0, 0, 0, 1));
      const glm::dvec3 nearest = glm::normalize(eye); // on the unit sphere, in render space
      const glm::dvec3 side = glm::normalize(glm::cross(nearest, glm::dvec3(0, 1, 0)));
      const auto pixel_of = [&](const glm::dvec3& p) {
        const glm::dvec4 q = vp * glm::dvec4(p, 1.0);
        return glm::dvec2(q.x / q.w * w / 2, q.y / q.w * h / 2);
      };
      const double apart = glm::length(pixel_of(nearest + side * (f * extent / b.radius)) - pixel_of(nearest));
      CHECK(apart == Approx(pixels).epsilon(1e-4)); // the camera is in float
    }
  // The whole mesh would do: nothing simplified on a mesh of at most mask_exact_faces faces.
  const scene s = sphere_scene(false);
  cluster_config c;
  REQUIRE(s.mesh.faces.size() <= c.mask_exact_faces);
  CHECK(mask_simplification_of(s, c, 4).exact());
  c.mask_exact_faces = s.mesh.faces.size() - 1;
  const auto m = mask_simplification_of(s, c, 4);
  CHECK_FALSE(m.exact());
  CHECK(m.fraction == ecove::geometry::proxy_fraction(c.mask_budget, 4));
  CHECK(m.options.error > 0.0);
}

TEST_CASE("make_scene_part: complement masks and the cull choice reach the settings", "[actors]") {
  for (bool inward : {false, true})
    for (const cull_mode cull : {cull_mode::automatic, cull_mode::back, cull_mode::none})
      for (bool depth_cull : {true, false}) {
        INFO((inward ? "inward" : "outward") << " sphere, cull " << cull << ", depth_cull " << depth_cull);
        const scene s = sphere_scene(inward);
        REQUIRE(s.closure.closed());
        owner_plan plan;
        plan.faces_of.resize(2);
        for (std::uint32_t f = 0; f < s.mesh.faces.size(); ++f)
          plan.faces_of[s.mesh.vertices[s.mesh.faces[f][0]].x < 0.0 ? 0 : 1].push_back(f);
        plan.digests = {1, 2};
        cluster_config c;
        c.mode = render_mode::jigsaw;
        c.masks = mask_mode::complement;
        c.cull = cull;
        c.depth_cull = depth_cull;
        c.mask_exact_faces = 0; // a sphere this small would keep exact masks
        c.mask_error = 20.0;    // pixels: a coarse sphere has no collapse within half a pixel
        std::string note = "(unset)";
        const auto proxies = build_proxies(s, c, plan);
        REQUIRE(proxies.size() == 2);
        const auto part = make_scene_part(s, c, plan, 1, refs_of(proxies), &note);
        CHECK(part.settings.cull_back == (cull != cull_mode::none));
        CHECK(part.settings.front_ccw == !inward);
        CHECK(part.settings.depth_cull == depth_cull);
        CHECK(part.own.face_ids == plan.faces_of[1]);
        // Peer 1's complement is set 0's proxy, simplified on its own to the whole budget.
        const ecove::geometry::set_proxy* other = &proxies[0];
        const auto expected = complement_block(s, std::span<const ecove::geometry::set_proxy* const>(&other, 1));
        ecove::geometry::complement_options o;
        o.error = mask_error_fraction(s.bounds, ecove::geometry::frame_of(s.mesh).extent, c); // scene.mask_error's pixels
        CHECK(proxies[0].triangles ==
              ecove::geometry::build_set_proxy(s.mesh, ecove::geometry::frame_of(s.mesh), plan.faces_of[0], c.mask_budget, o).triangles);
        CHECK(part.masks.triangles == expected.triangles);
        CHECK(part.masks.positions == expected.positions);
        CHECK(part.masks.offsets == expected.offsets);
        CHECK(part.exact_masks.face_ids.empty());
        CHECK(note.empty()); // half a sphere simplifies
      }
}

TEST_CASE("scene_part_size: the bytes of each part's own faces and masks, counted before the part is made", "[actors]") {
  if (!ecove::testing::need_mesh("bunny.ply", "a part's size is checked on a real mesh")) return;
  const auto c = config_for("jigsaw", "complement", "camp");
  REQUIRE(uses_proxies(c));
  const scene s = load_scene(c);
  for (std::uint32_t P : {2u, 3u, 5u}) {
    const auto plan = plan_owners(s, c, P);
    const auto proxies = build_proxies(s, c, plan);
    for (std::uint32_t p = 0; p < P; ++p) {
      INFO("P = " << P << ", peer " << p);
      const auto part = make_scene_part(s, c, plan, p, refs_of(proxies));
      const auto size = scene_part_size(s, plan, p, refs_of(proxies));
      CHECK(size.own == block_bytes(part.own));
      CHECK(size.masks == block_bytes(part.masks) + block_bytes(part.exact_masks));
      CHECK(size.masks > 0);
    }
  }
}
