// Atomic file writes: the output appears complete or not at all.
//
// The writer fills `<path>.tmp.<pid>` next to the target, then rename() replaces the target in
// one step, so a failed run never leaves a partial file and readers never see one.
#pragma once

#include <functional>
#include <string>

namespace stereo::io {

// Calls write(tmp_path) then renames tmp_path to path. On any exception from write, or a failed
// rename, the temporary file is removed and IoError (or the original exception) propagates.
// IoError before write() runs when path's directory is missing or not writable, or path is a
// directory.
void AtomicWrite(const std::string& path, const std::function<void(const std::string& tmp_path)>& write);
// Atomically writes a text / binary blob.
void WriteFileAtomic(const std::string& path, const std::string& content);

}  // namespace stereo::io
