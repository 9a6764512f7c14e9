// `lessmap`: the vehicle-side tool (DESIGN.md section 16). Dispatches to one subcommand per
// file (cmd_*.cc).
#include <iostream>

#include <CLI/CLI.hpp>

#include "client_sdk/tools/commands.h"

int main(int argc, char** argv) {
  CLI::App app{"lessmap: vehicle-side tools of LESS-Map Fleet (extract, eval, ...)"};
  app.require_subcommand(1);
  lessmap::tools::RegisterExtractCommand(app);
  lessmap::tools::RegisterMapCommand(app);
  lessmap::tools::RegisterLocalizationCommands(app);
  CLI::App* eval = lessmap::tools::RegisterEvalCommand(app);
  lessmap::tools::RegisterEvalMappingCommands(eval);
  lessmap::tools::RegisterCalibCommands(app, eval);
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e);
  }
  return 0;
}
