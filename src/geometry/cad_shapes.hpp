#pragma once
/// CAD-like shapes, generated: what a scanned model lacks and a machined part has. Thin walls,
/// through holes, fillets and a tube that passes close to itself. Each is closed, 2-manifold,
/// wound counter-clockwise seen from outside, and about 1 across. On the command line (and as
/// scene.mesh) each is NAME:N (mesh_source.hpp), N its resolution.

#include <cstdint>
#include <string_view>

#include "geometry/triangle_mesh.hpp"

namespace ecove::geometry {

/// A (2, 3) torus knot tube of `rings` x `sides` x 2 triangles (300 x 8: 4,800). Its tube passes
/// within 0.1 of itself where it crosses: slits there show a mask that is too coarse.
triangle_mesh torus_knot(std::uint32_t rings = 300, std::uint32_t sides = 8, double tube = 0.12);

/// A pipe: a tube of outer radius 0.5, wall `wall` thick, `length` long along z, its ends closed
/// by flat annuli. Thin walls: a mask that sinks or swells by the wall's thickness shows.
triangle_mesh pipe(double wall = 0.02, double length = 2.0, std::uint32_t sides = 96, std::uint32_t segments = 24);

/// A square plate 2 x 2 x `thickness` with a round through hole of radius `hole` at its centre:
/// a polar grid from the hole's edge to the square's edge, `rays` around, `steps` out.
triangle_mesh plate_with_hole(double hole = 0.45, double thickness = 0.08, std::uint32_t rays = 128, std::uint32_t steps = 12);

/// A box 2 x 1.2 x 0.6 with every edge filleted at `fillet`: a cube of n x n squares a side,
/// each point moved onto the inner box and out by the fillet along its direction from it.
triangle_mesh filleted_box(double fillet = 0.15, std::uint32_t n = 24);

/// The shape a spec names at resolution N ("torus-knot:1200": 1,200 rings of 24 sides), or
/// nothing when `name` names none of them: torus-knot (rings; sides N / 50, at least 8), pipe
/// (sides; N / 5 segments), plate (rays around the hole; N / 16 steps out), filleted-box (squares
/// along each side of the cube). Throws std::invalid_argument for N outside 4..4096.
bool is_cad_shape(std::string_view name);
triangle_mesh cad_shape(std::string_view name, std::uint32_t n);

} // namespace ecove::geometry
