// Where a program finds the data files it ships with (the DDS XML profiles,
// the scenarios, the figure scripts), with nothing of the source tree's
// location compiled in.
//
//   installed:  <prefix>/bin/<program>  reads  <prefix>/share/cas/<installed_rel>
//               (the path from the bin to the data folder is relative, set at
//               configure time from CMAKE_INSTALL_BINDIR and CMAKE_INSTALL_DATADIR)
//   build tree: <build>/<dir>/<program> reads  <source>/<source_rel>, the source
//               folder read at run time from <build>/cas-build-tree.txt, a file
//               the configure step writes into the top of the build tree.
//
// The program's folder is /proc/self/exe's. Docs: docs/package.md.
#pragma once

#include <filesystem>
#include <string_view>

namespace cas {

// The folder of the running program (from /proc/self/exe); empty if unknown.
std::filesystem::path program_dir();

// The installed data folder next to the running program
// (<program_dir>/../share/cas), whether or not it exists.
std::filesystem::path installed_data_dir();

// The source folder of the build tree the running program was built in
// (cas-build-tree.txt in the program's folder or one of its two parents);
// empty when the program does not run from a build tree.
std::filesystem::path build_tree_source_dir();

// A shipped data file: the installed one (installed_data_dir()/installed_rel)
// if it exists, else the source tree's (build_tree_source_dir()/source_rel)
// when the program runs from a build tree, else the installed path (which
// does not exist: the caller's error names where the file was expected).
//   data_file("profiles/loopback.xml", "dds/profiles/loopback.xml")
std::filesystem::path data_file(std::string_view installed_rel, std::string_view source_rel);

}  // namespace cas
