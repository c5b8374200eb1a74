// Output files that appear at their path only when complete, and leave no
// garbage behind when the process dies while writing (SIGKILL included).
//
// The bytes go to a file without a name (Linux O_TMPFILE) in the target's
// folder, locked with flock; commit() links it under the hidden partial name
// (partialPathFor) and renames that over the target, so the target is always
// either what it was or the whole new file. A process killed before commit()
// leaves nothing: the kernel frees an unnamed file with its last descriptor.
// Where the file system has no O_TMPFILE, the file is created under the
// partial name instead, locked the same way. Either way a named partial can
// outlive a killed process (briefly named, or the fallback), and every
// AtomicFile removes, before it writes, the partial files in its folder that
// no living process holds locked: nothing is left that is never cleaned up.
#pragma once

#include <memory>
#include <ostream>
#include <string>

namespace svi::sparse {

class AtomicFile {
public:
    enum class Mode { Unnamed, Named };  // Named: the fallback, chosen by tests

    /// Removes the folder's stale partial files, then opens the new file.
    /// Throws IoError naming the folder when it cannot be written.
    explicit AtomicFile(std::string target, Mode mode = Mode::Unnamed);
    /// Without commit(): the new file is discarded, the target untouched.
    ~AtomicFile();
    AtomicFile(const AtomicFile&) = delete;
    AtomicFile& operator=(const AtomicFile&) = delete;

    /// The stream to write; it throws std::ios_base::failure on write errors.
    std::ostream& stream();
    /// The file's descriptor, open for reading too (to check what was written).
    int descriptor() const;
    /// Flushes the stream and starts the disk writing everything written so
    /// far, without waiting for it (sync_file_range), so that commit()'s
    /// fsync has only the rest to wait for. Writers of large files call it
    /// as they go; it changes nothing about what the file holds.
    void writeBack();
    /// Flushes and syncs the file, then puts it in place of the target.
    /// Throws IoError (the target unchanged) when that fails.
    void commit();

    /// Whether the file has no name until commit() (false: the fallback).
    bool unnamed() const;

private:
    struct Impl;
    std::unique_ptr<Impl> impl_;
};

/// Removes the partial files in `folder` (".NAME.partial-PID") that no living
/// process holds locked; returns how many it removed.
int removeStalePartials(const std::string& folder);

}  // namespace svi::sparse
