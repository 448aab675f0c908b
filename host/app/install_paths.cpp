#include "host/app/install_paths.hpp"

#include <filesystem>
#include <system_error>

namespace spheroshear {

namespace fs = std::filesystem;

namespace {

bool same_directory(const fs::path& a, const fs::path& b) {
  std::error_code ec;
  const bool same = fs::equivalent(a, b, ec);
  return !ec && same;
}

}  // namespace

std::string resolve_scripts_dir(const std::string& exe, const char* env, const std::string& build_dir,
                                const std::string& source_scripts, const std::string& installed_rel) {
  if (env && *env) return fs::absolute(env).lexically_normal().string();
  const fs::path dir = fs::path(exe).parent_path();
  if (!build_dir.empty() && same_directory(dir, build_dir)) return source_scripts;
  return (dir / installed_rel).lexically_normal().string();
}

std::string self_exe_path() {
  std::error_code ec;
  const fs::path p = fs::read_symlink("/proc/self/exe", ec);
  return ec ? std::string() : p.string();
}

}  // namespace spheroshear
