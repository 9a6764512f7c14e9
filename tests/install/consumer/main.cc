// Creates a Session from a calibration that does not exist and prints the error: proves the
// installed header and libraries compile, link and run. Exit 0 when the error names the
// calibration, 1 otherwise.
#include <cstdio>
#include <string>

#include "lessmap/session.h"

int main() {
  lessmap::sdk::SessionOptions options;
  options.calibration_dir = "/nonexistent/lessmap/calib";
  options.map_file = "/nonexistent/map.lmap";
  auto session = lessmap::sdk::Session::Create(options);
  if (session.ok()) {
    std::printf("unexpected: session created\n");
    return 1;
  }
  const std::string message(session.status().message());
  std::printf("Session::Create: %s\n", session.status().ToString().c_str());
  std::printf("status name check: %s\n", lessmap::sdk::PoseStatusName(lessmap::sdk::PoseStatus::kLocalized));
  return message.find("/nonexistent/lessmap/calib") != std::string::npos ? 0 : 1;
}
