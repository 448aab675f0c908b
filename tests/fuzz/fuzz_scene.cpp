// Fuzz target: the scene parser (host/scene/scene.cpp).
//
// The input is TOML text. Lines after a line "#--set" are --set overrides,
// one a line ("section.key=value"), so the override path is fuzzed too.
// An accepted scene must survive the resolved-scene round trip: to_toml()
// parses again, to the same resolved text (host/scene/scene.hpp promises it).
#include <cstdint>
#include <string>
#include <vector>

#include "host/scene/scene.hpp"
#include "tests/fuzz/fuzz_support.hpp"

using namespace spheroshear;

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  std::string text(reinterpret_cast<const char*>(data), size);
  std::vector<std::string> sets;
  const std::string marker = "#--set\n";
  std::size_t at = text.rfind("\n" + marker);
  if (at != std::string::npos || text.rfind(marker, 0) == 0) {
    const std::size_t start = at == std::string::npos ? 0 : at + 1;
    std::string rest = text.substr(start + marker.size());
    text.resize(start);
    std::size_t b = 0;
    while (b <= rest.size() && sets.size() < 64) {
      std::size_t e = rest.find('\n', b);
      if (e == std::string::npos) e = rest.size();
      if (e > b) sets.push_back(rest.substr(b, e - b));
      b = e + 1;
    }
  }
  const std::string origin = "fuzz.toml";
  Scene scene;
  if (!fuzz::guarded("parse_scene", [&] { scene = parse_scene(text, origin, sets); })) return 0;
  const std::string resolved = to_toml(scene);
  Scene again;
  try {
    again = parse_scene(resolved, origin);
  } catch (const std::exception& e) {
    fuzz::bug(std::string("the resolved scene does not parse again: ") + e.what() +
              "\n--- resolved scene:\n" + resolved);
  }
  const std::string twice = to_toml(again);
  if (twice != resolved)
    fuzz::bug("the resolved scene changes when parsed again\n--- first:\n" + resolved +
              "\n--- second:\n" + twice);
  return 0;
}
