#include "sparse/atomic_file.h"

#include <dirent.h>
#include <fcntl.h>
#include <sys/file.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <cstdio>
#include <cstring>
#include <ext/stdio_filebuf.h>
#include <filesystem>

#include "sparse/errors.h"
#include "sparse/store.h"

namespace svi::sparse {

namespace fs = std::filesystem;

namespace {

std::string folderOf(const std::string& target) {
    const fs::path parent = fs::path(target).parent_path();
    return parent.empty() ? "." : parent.string();
}

/// ".NAME.partial-PID": the names partialPathFor gives.
bool isPartialName(const std::string& name) {
    const auto at = name.rfind(".partial-");
    if (name.size() < 2 || name[0] != '.' || at == std::string::npos || at == 0) return false;
    const std::string pid = name.substr(at + 9);
    return !pid.empty() && pid.find_first_not_of("0123456789") == std::string::npos;
}

void syncFolder(const std::string& folder) {
    const int d = ::open(folder.c_str(), O_RDONLY | O_DIRECTORY | O_CLOEXEC);
    if (d < 0) return;
    ::fsync(d);  // the rename durable too; a failure here loses nothing already in place
    ::close(d);
}

}  // namespace

int removeStalePartials(const std::string& folder) {
    DIR* dir = ::opendir(folder.c_str());
    if (!dir) return 0;
    int removed = 0;
    while (const dirent* e = ::readdir(dir)) {
        const std::string name = e->d_name;
        if (!isPartialName(name)) continue;
        const std::string path = folder + "/" + name;
        const int fd = ::open(path.c_str(), O_RDONLY | O_NOFOLLOW | O_CLOEXEC | O_NONBLOCK);
        if (fd < 0) continue;
        // A writer holds its partial locked for as long as it lives; the lock
        // goes with its last descriptor, so a free lock means a dead writer.
        struct stat held {}, named {};
        if (::flock(fd, LOCK_EX | LOCK_NB) == 0 && ::fstat(fd, &held) == 0 && S_ISREG(held.st_mode) &&
            ::lstat(path.c_str(), &named) == 0 && named.st_dev == held.st_dev && named.st_ino == held.st_ino &&
            ::unlink(path.c_str()) == 0) {
            std::fprintf(stderr, "svi: removed %s, left by a run that did not finish\n", path.c_str());
            ++removed;
        }
        ::close(fd);
    }
    ::closedir(dir);
    return removed;
}

struct AtomicFile::Impl {
    std::string target, folder, partial;
    int fd = -1;
    bool named = false;     // the partial name exists (fallback, or linked in commit)
    bool committed = false;
    bool fallback = false;  // created under the partial name
    off_t writtenBack = 0;  // writeBack() has started the disk on [0, writtenBack)
    std::unique_ptr<__gnu_cxx::stdio_filebuf<char>> buf;
    std::unique_ptr<std::ostream> os;

    void discard() {
        os.reset();
        buf.reset();  // closes fd, releasing the lock; an unnamed file is freed here
        fd = -1;
        if (named && !committed) ::unlink(partial.c_str());
    }
};

AtomicFile::AtomicFile(std::string target, Mode mode) : impl_(std::make_unique<Impl>()) {
    Impl& m = *impl_;
    m.target = std::move(target);
    m.folder = folderOf(m.target);
    m.partial = partialPathFor(m.target);
    removeStalePartials(m.folder);
    if (mode == Mode::Unnamed) {
        m.fd = ::open(m.folder.c_str(), O_TMPFILE | O_RDWR | O_CLOEXEC, 0666);
        // File systems without O_TMPFILE answer EOPNOTSUPP (or EISDIR/EINVAL
        // on old kernels): fall back to a named, locked partial.
        if (m.fd < 0 && errno != EOPNOTSUPP && errno != EISDIR && errno != EINVAL)
            throw IoError("cannot create a file in " + m.folder + ": " + std::strerror(errno));
    }
    if (m.fd < 0) {
        for (int attempt = 0; m.fd < 0; ++attempt) {
            m.fd = ::open(m.partial.c_str(), O_CREAT | O_EXCL | O_RDWR | O_CLOEXEC, 0666);
            if (m.fd < 0) throw IoError("cannot create " + m.partial + ": " + std::strerror(errno));
            ::flock(m.fd, LOCK_EX);
            // Another run's clean-up may have taken it between open and flock.
            struct stat st {};
            if (::fstat(m.fd, &st) == 0 && st.st_nlink > 0) break;
            ::close(m.fd);
            m.fd = -1;
            if (attempt == 3) throw IoError("cannot keep " + m.partial + ": removed while being created");
        }
        m.named = m.fallback = true;
    } else {
        ::flock(m.fd, LOCK_EX);
    }
    m.buf = std::make_unique<__gnu_cxx::stdio_filebuf<char>>(m.fd, std::ios::out | std::ios::binary, size_t(1) << 20);
    m.os = std::make_unique<std::ostream>(m.buf.get());
    m.os->exceptions(std::ios::badbit | std::ios::failbit);
}

AtomicFile::~AtomicFile() {
    if (impl_ && !impl_->committed) impl_->discard();
}

std::ostream& AtomicFile::stream() { return *impl_->os; }

int AtomicFile::descriptor() const { return impl_->fd; }

bool AtomicFile::unnamed() const { return !impl_->fallback; }

void AtomicFile::writeBack() {
    Impl& m = *impl_;
    m.os->flush();
    const off_t end = ::lseek(m.fd, 0, SEEK_CUR);
    if (end <= m.writtenBack) return;
    // Advice only: where it fails (a file system without it), commit()'s
    // fsync still writes everything.
    ::sync_file_range(m.fd, m.writtenBack, end - m.writtenBack, SYNC_FILE_RANGE_WRITE);
    m.writtenBack = end;
}

void AtomicFile::commit() {
    Impl& m = *impl_;
    m.os->flush();
    if (::fsync(m.fd) != 0) throw IoError("writing " + m.target + " failed: " + std::strerror(errno));
    if (!m.named) {
        // Linking by /proc needs no privilege (AT_EMPTY_PATH would). From here
        // to the rename the partial has a name, held locked.
        const std::string self = "/proc/self/fd/" + std::to_string(m.fd);
        if (::linkat(AT_FDCWD, self.c_str(), AT_FDCWD, m.partial.c_str(), AT_SYMLINK_FOLLOW) != 0)
            throw IoError("cannot link " + m.partial + ": " + std::strerror(errno));
        m.named = true;
    }
    if (::rename(m.partial.c_str(), m.target.c_str()) != 0)
        throw IoError("cannot rename " + m.partial + " to " + m.target + ": " + std::strerror(errno));
    m.committed = true;
    syncFolder(m.folder);
    m.os.reset();
    m.buf.reset();
    m.fd = -1;
}

}  // namespace svi::sparse
