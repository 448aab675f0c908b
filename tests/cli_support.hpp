// Helpers for tests that drive the spheroshear binary as a user would.
#pragma once

#include <sys/wait.h>
#include <unistd.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>

namespace spheroshear::test {

struct Result {
  int code;
  std::string output;  // stdout and stderr together
};

// Runs `spheroshear ARGS` in `dir`, capturing output and the exit status;
// `env` ("NAME=value ...") is set for the binary only.
inline Result run_cli(const std::string& args, const std::filesystem::path& dir = ".", const std::string& env = "") {
  const std::string log = (std::filesystem::temp_directory_path() / ("spheroshear_cli_" + std::to_string(getpid()) + ".log")).string();
  const std::string cmd = "cd '" + dir.string() + "' && " + env + " " SPHEROSHEAR_BINARY " " + args + " > '" + log + "' 2>&1";
  const int status = std::system(cmd.c_str());
  std::ifstream in(log);
  std::stringstream ss;
  ss << in.rdbuf();
  std::filesystem::remove(log);
  return {WIFEXITED(status) ? WEXITSTATUS(status) : -1, ss.str()};
}

inline std::filesystem::path fresh_dir(const std::string& name) {
  const auto d = std::filesystem::temp_directory_path() / ("spheroshear_test_" + name + "_" + std::to_string(getpid()));
  std::filesystem::remove_all(d);
  std::filesystem::create_directories(d);
  return d;
}

inline std::string slurp(const std::filesystem::path& p) {
  std::ifstream in(p, std::ios::binary);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

inline void write_file(const std::filesystem::path& p, const std::string& text) {
  std::ofstream(p, std::ios::binary) << text;
}

inline nlohmann::json read_json(const std::filesystem::path& p) { return nlohmann::json::parse(slurp(p)); }

}  // namespace spheroshear::test
