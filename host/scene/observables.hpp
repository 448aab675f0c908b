// The names of the online observables, as [sample] observables and
// `analyze --what` take them. The scene validates its list against them and
// host/analysis computes them, so the list lives here, below both.
#pragma once

#include <string>
#include <vector>

namespace spheroshear {

// Observable names as used by --what, in the order they are written.
const std::vector<std::string>& analysis_observables();

}  // namespace spheroshear
