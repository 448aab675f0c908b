// Ordered initial configurations of the seed's Sec. V (docs/initial.md).
//
// Owns the starts of initial.kind = "bidisperse_stacks", "phase_separated",
// "single_size_rows", "lattice", "lattice_defect", "lattice_row_shifts" and
// "lattice_column_shifts": a close-packed reference arrangement of rods
// aligned with the flow (each rod fills its tile, the tiles fill the box), its
// affine expansion (centres and box scaled, shapes kept) to exactly the
// scene's packing fraction, and a random displacement of each rod uniform
// over its Voronoi cell of the expanded lattice of centres, restricted to
// places where it overlaps no other rod. The box, and so L_x / L_y, follows
// from the arrangement. Everything random comes from system.seed.
#pragma once

#include "host/setup/init.hpp"
#include "host/scene/scene.hpp"

namespace spheroshear {

// True for the kinds above.
bool is_ordered(InitialKind kind);

struct OrderedInfo {
  int rows = 0, columns = 0;       // as docs/initial.md defines them per kind
  double width0 = 0, height0 = 0;  // the close-packed reference box
  double scale = 1;                // expansion factor: box = scale x reference
  double max_packing = 0;          // densest packing reachable without overlaps
  int kept_at_site = 0;            // rods that found no free place in max_attempts tries
};

// Fills positions, orientations and the box of `layout`, whose sizes come
// from make_layout (bidisperse: small rods at even, big at odd indices).
// Throws InputError naming the key: system.n when it does not match the
// arrangement, system.packing_fraction above the reachable maximum.
OrderedInfo place_ordered(SystemLayout& layout, const Scene& scene);

}  // namespace spheroshear
