#pragma once
/// Context-Aware Mesh Partitioning (thesis 3.2): fragments grouped into one owner set per
/// rendering node, spatially compact (k-means, Algorithm 3.1), then rebalanced on the cost of
/// eq. 3.1 (Algorithm 3.2). Pure: no rendering, no actors; timings and footprints come in.

#include <cstddef>
#include <cstdint>
#include <vector>

#include <glm/vec3.hpp>

namespace ecove::geometry {

/// What CAMP knows of one fragment for one viewpoint.
struct camp_fragment {
  glm::dvec3 centroid{0.0};           ///< zeta(o), mesh units, best relative to the scene's centre (sums stay exact)
  double render_ms = 0.0;             ///< RT(o, v): measured last frame, or estimated from polygons
  /// Time to draw its mask, which every *other* node draws (the jigsaw's masks; 0 leaves them out,
  /// as the thesis's model does). A node's load then adds the masks of all fragments it does not own.
  double mask_ms = 0.0;
  std::vector<std::uint16_t> cells;   ///< footprint: grid cells (y * W + x) its bounding box covers
};

struct camp_options {
  std::uint32_t nodes = 1;            ///< P >= 1
  std::size_t grid_cells = 80;        ///< W x H (10 x 8 by default, the thesis's footnote 5)
  double cell_ms = 0.1;               ///< C_T: time to send one cell's pixels, ms
  std::size_t max_kmeans_iterations = 100;
  std::size_t max_moves = 100000;     ///< bound on Algorithm 3.2's moves
};

/// A P-way partition and its figures. Sets may be empty (P larger than the fragment count).
struct owner_sets {
  std::vector<std::uint32_t> set_of;  ///< per fragment, 0..P-1
  std::vector<double> render_ms;      ///< RT(S_i), plus the masks of the fragments outside S_i
  std::vector<std::size_t> footprint; ///< FPS(S_i), cells
  std::vector<double> load_ms;        ///< L(S_i) = RT(S_i) + C_T FPS(S_i)
  double max_load_ms = 0.0;
  double transmission_ms = 0.0;       ///< C_T sum FPS(S_i)
  double cost_ms = 0.0;               ///< eq. 3.1: max of the two above
  std::size_t locality_violations = 0;///< fragments nearer another set's centroid than their own
  std::size_t moves = 0;              ///< fragments Algorithm 3.2 moved
};

/// The figures of a given assignment (set_of), for fragments and options as above.
owner_sets evaluate_owner_sets(const std::vector<camp_fragment>& fragments, std::vector<std::uint32_t> set_of,
                               const camp_options& options);

/// Algorithm 3.1 alone: k-means on centroids, seeded deterministically (farthest-point from the
/// fragment with the most render time; coincident centroids and empty clusters are reseeded by
/// index), Lloyd iterations until no assignment changes. Same input, same sets.
owner_sets kmeans_owner_sets(const std::vector<camp_fragment>& fragments, const camp_options& options);

/// Algorithms 3.1 and 3.2: k-means, then, while the cost is set by the load term, move the
/// fragment of the most loaded set that lies nearest another set's centroid, trying nearer
/// candidates first, accepting a move only when eq. 3.1's cost falls. Beyond the thesis: once
/// the transmission term sets the cost, moves that lower the maximum load without raising the
/// cost are still taken. Stops when no move helps, or after max_moves.
owner_sets choose_owner_sets(const std::vector<camp_fragment>& fragments, const camp_options& options);

/// Algorithm 3.2 from a given assignment (the rebalance after membership changes).
owner_sets rebalance_owner_sets(const std::vector<camp_fragment>& fragments, std::vector<std::uint32_t> set_of,
                                const camp_options& options);

/// Node `leaving` is gone: its fragments go to the nearest remaining set centroids (nothing
/// else moves), sets above it are renumbered down, then the rebalance runs. options.nodes is
/// the count before the leave.
owner_sets owner_sets_after_leave(const std::vector<camp_fragment>& fragments, const owner_sets& before,
                                  std::uint32_t leaving, const camp_options& options);

/// A node joins as set P (options.nodes is the count before the join): seeded at the fragment of
/// the most loaded set farthest from that set's centroid, it takes the fragments nearer to it
/// than to their own centroid, then the rebalance runs.
owner_sets owner_sets_after_join(const std::vector<camp_fragment>& fragments, const owner_sets& before,
                                 const camp_options& options);

/// Frame time of eq. 3.2: max(max_i L(S_i,f), C_T sum FPS(S_i,f-1)).
double expected_frame_time(const owner_sets& this_frame, const owner_sets& previous_frame);

/// Fragments whose set differs between two partitions, after matching set labels greedily by
/// overlap (so that a full re-run with other labels is compared fairly).
std::size_t fragments_moved(const std::vector<std::uint32_t>& a, const std::vector<std::uint32_t>& b, std::uint32_t sets);

} // namespace ecove::geometry
