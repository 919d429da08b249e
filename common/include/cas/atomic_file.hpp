// Writing a file so that a reader (or a crash) never sees it half-written: the
// text goes to a temporary file in the same folder, which is flushed to disk
// (fsync), renamed over the target, and the folder is synced so the rename
// itself survives a power loss. The one helper every results file, and every
// checkpoint, uses.
#pragma once

#include <filesystem>
#include <string>
#include <string_view>
#include <vector>

namespace cas {

// What a write survives. kPowerLoss: the file and the rename are synced (two
// fsyncs, about 8 ms on this project's VM disk). kProcessCrash: the same
// temporary file and rename, no fsync: a killed process (SIGKILL) never leaves
// it half-written, since the kernel keeps what was written, but a power loss
// may lose it; only for a file whose loss a reader detects (a study's run
// scenario.yaml, checked against the scenario_hash of the fsync'd summary.json).
enum class Durability { kPowerLoss, kProcessCrash };

// Writes `text` to `path` atomically. On failure the target is untouched, the
// temporary file is removed, and std::runtime_error names the path and the
// reason (a target that is a folder is refused before anything is written).
void write_file_atomically(const std::filesystem::path& path, std::string_view text,
                           Durability durability = Durability::kPowerLoss);

// One file of write_files_atomically.
struct FileText {
  std::filesystem::path path;
  std::string text;
};

// Writes several files, each atomically as write_file_atomically does, with
// their syncs shared: every text goes to its temporary file and its write-back
// is started at once (sync_file_range), then each temporary file is fsync'd
// (the first waits for the disk; the others mostly find their data written by
// the same journal commit), the files but the last are renamed and their
// folders synced, then the last is renamed and its folder synced. So a reader
// or a crash sees each file whole or not at all, and the last file (a run's
// summary.json: the mark of a finished run) only once the others are on disk.
// kPowerLoss costs about 3 commits of the file system whatever the number of
// files (write_file_atomically: 2 per file). On failure, std::runtime_error
// names the path and the reason; the files renamed before it stay, the others
// are untouched, and no temporary file is left.
void write_files_atomically(const std::vector<FileText>& files, Durability durability = Durability::kPowerLoss);

}  // namespace cas
