// Writing a file so that a reader (or a crash) never sees it half-written: the
// text goes to a temporary file in the same folder, which is flushed to disk
// (fsync), renamed over the target, and the folder is synced so the rename
// itself survives a power loss. The one helper every results file, and every
// checkpoint, uses.
#pragma once

#include <filesystem>
#include <string_view>

namespace cas {

// Writes `text` to `path` atomically. On failure the target is untouched, the
// temporary file is removed, and std::runtime_error names the path and the
// reason (a target that is a folder is refused before anything is written).
void write_file_atomically(const std::filesystem::path& path, std::string_view text);

}  // namespace cas
