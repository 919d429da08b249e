#include "cas/data_files.hpp"

#include <fstream>
#include <string>
#include <system_error>

#ifndef CAS_BINDIR_TO_DATADIR
#error "CAS_BINDIR_TO_DATADIR (the bin folder's relative path to share/cas) is set by common/CMakeLists.txt"
#endif

namespace cas {

namespace fs = std::filesystem;

fs::path program_dir() {
  std::error_code ec;
  const fs::path exe = fs::read_symlink("/proc/self/exe", ec);
  if (ec || exe.empty()) return {};
  return exe.parent_path();
}

fs::path installed_data_dir() {
  const fs::path dir = program_dir();
  if (dir.empty()) return {};
  return (dir / CAS_BINDIR_TO_DATADIR).lexically_normal();
}

fs::path build_tree_source_dir() {
  fs::path dir = program_dir();
  // Programs sit at <build>/<dir>/ (robot_agent/, dds/, tests/, ...) or at <build>/.
  for (int up = 0; up < 3 && !dir.empty(); ++up) {
    std::ifstream marker(dir / "cas-build-tree.txt");
    std::string source;
    if (marker && std::getline(marker, source) && !source.empty()) return source;
    if (dir == dir.parent_path()) break;
    dir = dir.parent_path();
  }
  return {};
}

fs::path data_file(std::string_view installed_rel, std::string_view source_rel) {
  const fs::path data = installed_data_dir();
  std::error_code ec;
  if (!data.empty() && fs::exists(data / installed_rel, ec)) return data / installed_rel;
  const fs::path source = build_tree_source_dir();
  if (!source.empty()) return source / source_rel;
  return data / installed_rel;
}

}  // namespace cas
