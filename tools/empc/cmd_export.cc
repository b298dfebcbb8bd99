// SPDX-License-Identifier: MIT
// empc export: a table as dependency-free C99 source.
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <nlohmann/json.hpp>
#include <stdexcept>

#include "empc/cli_args.h"
#include "empc/commands.h"
#include "empc/deploy/c_export.h"
#include "empc/regions/table_io.h"

namespace empc::cli {
namespace {

const char* kHelp =
    "usage: empc export TABLE --c DIR [--float] [--prefix NAME] [--float-tolerance T] [--json]\n\n"
    "Writes DIR/NAME.h and DIR/NAME.c: the table's halfspaces, regions, laws and\n"
    "search tree as static const arrays and\n"
    "    int NAME_evaluate(const NAME_real theta[P], NAME_real out[D])\n"
    "returning the region id (out = its affine law) or -1 outside every stored\n"
    "region (the caller's fallback then applies). The point location is the C++\n"
    "evaluator's (same tolerance, same order): in double the result is\n"
    "bit-identical. An MPC table also gets NAME_reset / NAME_step (theta from x,\n"
    "sigma, r; clamped input; integrator update). Plain C99, no library.\n"
    "  --prefix NAME        C identifier prefix and file name (default empc_table)\n"
    "  --float              float arrays and arithmetic (NAME_real = float)\n"
    "  --float-tolerance T  membership tolerance of the float variant (default: the\n"
    "                       table's; the signed shared facets leave no gaps in float)\n"
    "  --json               print a summary (files, bytes) to stdout\n";

void WriteFile(const std::filesystem::path& path, const std::string& text) {
  const std::filesystem::path tmp = path.string() + ".tmp";
  {
    std::ofstream f(tmp, std::ios::binary);
    f << text;
    f.close();
    if (!f) throw std::runtime_error("cannot write " + tmp.string());
  }
  std::filesystem::rename(tmp, path);
}

}  // namespace

int RunExport(const Argv& argv) {
  Args a(argv, {"c", "prefix", "float-tolerance"}, {"float", "json"});
  if (a.Has("help")) return std::fputs(kHelp, stdout), 0;
  if (a.positional().size() != 1) throw UsageError("expected exactly one TABLE");
  if (!a.Has("c")) throw UsageError("missing --c DIR (the only export target)");
  deploy::CExportOptions o;
  o.prefix = a.String("prefix", o.prefix);
  if (!deploy::IsCIdentifier(o.prefix))
    throw UsageError("--prefix '" + o.prefix + "' is not a C identifier");
  o.single_precision = a.Flag("float");
  o.float_tolerance = a.Double("float-tolerance", 0);
  if (a.Has("float-tolerance") && (!(o.float_tolerance > 0) || o.float_tolerance > 1))
    throw UsageError("--float-tolerance must be in (0, 1]");
  const std::string table_path = a.positional()[0];
  const regions::Table table = regions::LoadTable(table_path);
  const deploy::CExport e = deploy::ExportC(table, o);
  const std::filesystem::path dir = a.String("c");
  std::filesystem::create_directories(dir);
  WriteFile(dir / e.header_name, e.header);
  WriteFile(dir / e.source_name, e.source);
  std::fprintf(stderr, "%s: %d regions -> %s (%zu bytes), %s (%zu bytes), %s\n",
               table_path.c_str(), table.num_regions(), (dir / e.header_name).c_str(),
               e.header.size(), (dir / e.source_name).c_str(), e.source.size(),
               o.single_precision ? "float" : "double");
  if (a.Flag("json")) {
    nlohmann::json j = {{"table", table_path},
                        {"header", (dir / e.header_name).string()},
                        {"source", (dir / e.source_name).string()},
                        {"header_bytes", e.header.size()},
                        {"source_bytes", e.source.size()},
                        {"precision", o.single_precision ? "float" : "double"},
                        {"regions", table.num_regions()},
                        {"has_controller", e.header.find("_HAS_CONTROLLER 1") != std::string::npos}};
    std::cout << j.dump(2) << "\n";
  }
  return 0;
}

}  // namespace empc::cli
