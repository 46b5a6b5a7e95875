// facerig: the command line and, with no arguments, the editor.
#include <clocale>
#include <cstdio>
#include <string>
#include <vector>

#include "app/cli.h"
#include "core/error.h"
#include "core/memory.h"

using namespace facerig;

static void print_usage() {
  std::printf(
      "facerig — build a per-person face rig from capture sessions and pose it by control points\n\n"
      "usage: facerig [VERB] [ARGS...]      (no verb: open the editor on the bundled sample person)\n\n"
      "verbs:\n");
  for (const auto& v : cli::verbs()) std::printf("  %-12s %s\n", v.name.c_str(), v.summary.c_str());
  std::printf(
      "\n'facerig VERB --help' explains a verb, its options and its defaults.\n"
      "All lengths are millimetres. Errors name the file and the problem and exit with status 1.\n");
}

int main(int argc, char** argv) {
  keep_freed_memory();
  // Numbers in every file are written and read with '.' decimals whatever the user's
  // locale (a library that calls setlocale must not turn 0.5 into 0,5).
  std::setlocale(LC_ALL, "");
  std::setlocale(LC_NUMERIC, "C");
  std::vector<std::string> args(argv + 1, argv + argc);
  if (!args.empty() && (args[0] == "--help" || args[0] == "-h" || args[0] == "help")) {
    if (args.size() > 1)
      args = {args[1], "--help"};
    else {
      print_usage();
      return 0;
    }
  }
  if (!args.empty() && args[0] == "--version") {
    std::printf("facerig %s\n", FACERIG_VERSION);
    return 0;
  }
  const std::string name = args.empty() ? "edit" : args[0];
  if (!args.empty()) args.erase(args.begin());
  for (const auto& v : cli::verbs()) {
    if (v.name != name) continue;
    try {
      const cli::Args parsed(args, v.flags);
      if (parsed.help()) {
        std::printf("%s", v.help.c_str());
        return 0;
      }
      return v.run(parsed);
    } catch (const Error& e) {
      std::fprintf(stderr, "facerig %s: error: %s\n", name.c_str(), cli::cli_message(e).c_str());
      return 1;
    } catch (const std::exception& e) {
      std::fprintf(stderr, "facerig %s: error: %s\n", name.c_str(), e.what());
      return 1;
    }
  }
  std::fprintf(stderr, "facerig: unknown verb '%s' (see 'facerig --help')\n", name.c_str());
  return 2;
}
