#include "host/scene/observables.hpp"

namespace spheroshear {

const std::vector<std::string>& analysis_observables() {
  static const std::vector<std::string> names = {
      "orientation",          "flow_profile",         "velocity_correlation",
      "density_correlation",  "nematic_correlation",  "angular_velocity_correlation",
      "correlation_lengths",  "nematic_field",        "strain_windows"};
  return names;
}

}  // namespace spheroshear
