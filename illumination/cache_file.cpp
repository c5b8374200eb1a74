#include "illumination/cache_file.h"

#include <fcntl.h>
#include <libdeflate.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <ios>
#include <ostream>
#include <sstream>

#include "sparse/atomic_file.h"
#include "sparse/errors.h"
#include "sparse/store_format.h"

namespace svi::illumination {

// The layout (little-endian; docs/store-format.md "Cache files"):
//   header   "SVICACHE", u32 version, u32 0
//   records  each recordWords u32 compressed with DEFLATE (RFC 1951),
//            where the directory says
//   directory  u32 sections; per section: u32 n, name[n], u64 store digest,
//            u32 n, key[n], u32 recordWords, u64 records; per record:
//            u32 level, x, y, z, u64 offset, u32 stored bytes, u32 CRC-32
//            of the stored bytes
//   trailer  u64 directory offset, u64 directory bytes, u32 CRC-32 of the
//            directory, u32 0, "SVICEND1"
// The directory sits at the end so that records stream out as they are
// computed and the file is written once.
namespace {
constexpr char kMagic[8] = {'S', 'V', 'I', 'C', 'A', 'C', 'H', 'E'};
constexpr char kEndMagic[8] = {'S', 'V', 'I', 'C', 'E', 'N', 'D', '1'};
constexpr uint32_t kVersion = 1;
constexpr uint64_t kHeaderBytes = 16, kTrailerBytes = 32, kRecordEntryBytes = 32;
// Level 1: the cache's smooth 16-bit values shrink about 4x (the phantom's
// lao, pwi and sh caches, 18.5 MB) at a small fraction of their update time.
constexpr int kDeflateLevel = 1;

void preadAll(int fd, void* out, uint64_t bytes, uint64_t offset, const std::string& file) {
    auto* p = static_cast<char*>(out);
    while (bytes > 0) {
        const ssize_t n = ::pread(fd, p, bytes, off_t(offset));
        if (n < 0 && errno == EINTR) continue;
        if (n <= 0) throw IoError("reading " + file + " failed: " + (n < 0 ? std::strerror(errno) : "unexpected end"));
        p += n;
        bytes -= uint64_t(n);
        offset += uint64_t(n);
    }
}

// Bounds-checked reads of the directory's fields.
class Cursor {
public:
    Cursor(const std::string& file, const std::vector<char>& b) : file_(file), b_(b) {}
    template <class T>
    T get(const std::string& field) {
        T v;
        need(sizeof v, field);
        std::memcpy(&v, b_.data() + at_, sizeof v);
        at_ += sizeof v;
        return v;
    }
    std::string text(const std::string& field) {
        const uint32_t n = get<uint32_t>(field);
        need(n, field);
        std::string s(b_.data() + at_, n);
        at_ += n;
        return s;
    }
    bool done() const { return at_ == b_.size(); }

private:
    void need(uint64_t n, const std::string& field) const {
        if (n > b_.size() - at_) throw InputError(file_, field, "runs past the end of the directory");
    }
    const std::string& file_;
    const std::vector<char>& b_;
    size_t at_ = 0;
};

template <class T>
void put(std::ostream& os, const T& v) {
    os.write(reinterpret_cast<const char*>(&v), sizeof v);
}
void putText(std::ostream& os, const std::string& s) {
    put(os, uint32_t(s.size()));
    os.write(s.data(), std::streamsize(s.size()));
}

std::string recordField(const std::string& section, const sparse::BrickKey& k) {
    return section + " record (level " + std::to_string(k.level) + ", brick " + std::to_string(k.x) + "," +
           std::to_string(k.y) + "," + std::to_string(k.z) + ")";
}
}  // namespace

uint64_t digestAppend(uint64_t h, const void* data, size_t bytes) {
    const auto* p = static_cast<const unsigned char*>(data);
    for (size_t i = 0; i < bytes; ++i) h = (h ^ p[i]) * 1099511628211ull;
    return h;
}

uint64_t storeDigest(const sparse::Store& store) {
    const sparse::StoreInfo& si = store.info();
    uint64_t h = kDigestStart;
    auto add = [&](const auto& v) { h = digestAppend(h, &v, sizeof v); };
    add(si.dims);
    add(si.type);
    add(si.spacing);
    add(si.origin);
    add(si.axes);
    add(si.brickSize);
    add(si.background);
    add(si.levels.size());
    for (uint32_t l = 0; l < si.levels.size(); ++l)
        for (const sparse::BrickKey& k : store.storedBricks(l)) {
            add(k);
            add(store.stats(k)->checksum);
        }
    return h;
}

std::string cacheFileBeside(const std::string& storePath) {
    const std::string ext = ".vdb";
    const bool vdb = storePath.size() > ext.size() && storePath.compare(storePath.size() - ext.size(), ext.size(), ext) == 0;
    return (vdb ? storePath.substr(0, storePath.size() - ext.size()) : storePath) + ".svicache";
}

struct CacheFile::Writer {
    explicit Writer(const std::string& path) : file(path) {
        file.stream().write(kMagic, sizeof kMagic);
        put(file.stream(), kVersion);
        put(file.stream(), uint32_t(0));
        size = kHeaderBytes;
    }
    uint64_t write(const void* data, uint64_t bytes) {
        const uint64_t at = size;
        file.stream().write(static_cast<const char*>(data), std::streamsize(bytes));
        size += bytes;
        return at;
    }
    sparse::AtomicFile file;
    uint64_t size = 0;
};

CacheFile::CacheFile(std::string path) : path_(std::move(path)) {
    fd_ = ::open(path_.c_str(), O_RDONLY | O_CLOEXEC);
    if (fd_ < 0) {
        if (errno == ENOENT) return;
        throw InputError(path_, "", std::string("cannot open the cache file: ") + std::strerror(errno));
    }
    try {
        readDirectory();
    } catch (...) {
        ::close(fd_);
        throw;
    }
}

void CacheFile::FreeCompressor::operator()(libdeflate_compressor* c) const { libdeflate_free_compressor(c); }
void CacheFile::FreeDecompressor::operator()(libdeflate_decompressor* d) const { libdeflate_free_decompressor(d); }

CacheFile::~CacheFile() {
    if (fd_ >= 0) ::close(fd_);
}

void CacheFile::readDirectory() {
    struct stat st {};
    if (::fstat(fd_, &st) != 0 || !S_ISREG(st.st_mode)) throw InputError(path_, "", "not a regular file");
    const uint64_t size = uint64_t(st.st_size);
    if (size < kHeaderBytes + kTrailerBytes) throw InputError(path_, "header", "too short for a cache file");
    char head[kHeaderBytes];
    preadAll(fd_, head, kHeaderBytes, 0, path_);
    if (std::memcmp(head, kMagic, sizeof kMagic) != 0) throw InputError(path_, "header", "not an svi cache file");
    uint32_t version;
    std::memcpy(&version, head + 8, 4);
    if (version != kVersion)
        throw InputError(path_, "version", "is " + std::to_string(version) + ", this svi reads " + std::to_string(kVersion));
    char tail[kTrailerBytes];
    preadAll(fd_, tail, kTrailerBytes, size - kTrailerBytes, path_);
    uint64_t dirAt, dirBytes;
    uint32_t dirCrc;
    std::memcpy(&dirAt, tail, 8);
    std::memcpy(&dirBytes, tail + 8, 8);
    std::memcpy(&dirCrc, tail + 16, 4);
    if (std::memcmp(tail + 24, kEndMagic, sizeof kEndMagic) != 0)
        throw InputError(path_, "trailer", "missing (the file is cut short or was not written by svi)");
    if (dirAt < kHeaderBytes || dirAt > size - kTrailerBytes || dirBytes != size - kTrailerBytes - dirAt)
        throw InputError(path_, "trailer", "the directory's offset and size do not fit the file");
    std::vector<char> dir(dirBytes);
    preadAll(fd_, dir.data(), dirBytes, dirAt, path_);
    if (sparse::format::checksum(dir.data(), dir.size()) != dirCrc) throw InputError(path_, "directory", "CRC-32 does not match");
    Cursor c(path_, dir);
    const uint32_t sections = c.get<uint32_t>("directory");
    for (uint32_t i = 0; i < sections; ++i) {
        const std::string where = "section " + std::to_string(i);
        const std::string name = c.text(where + " name");
        Section s;
        s.store = c.get<uint64_t>(name + " store digest");
        s.key = c.text(name + " key");
        s.recordWords = c.get<uint32_t>(name + " record size");
        const uint64_t n = c.get<uint64_t>(name + " records");
        if (s.recordWords == 0) throw InputError(path_, name + " record size", "is 0");
        if (n > dirBytes / kRecordEntryBytes) throw InputError(path_, name + " records", "more than the directory holds");
        for (uint64_t r = 0; r < n; ++r) {
            sparse::BrickKey k;
            k.level = c.get<uint32_t>(name + " record");
            k.x = c.get<uint32_t>(name + " record");
            k.y = c.get<uint32_t>(name + " record");
            k.z = c.get<uint32_t>(name + " record");
            Record rec;
            rec.offset = c.get<uint64_t>(recordField(name, k));
            rec.bytes = c.get<uint32_t>(recordField(name, k));
            rec.crc = c.get<uint32_t>(recordField(name, k));
            if (rec.offset < kHeaderBytes || rec.offset > dirAt || rec.bytes > dirAt - rec.offset)
                throw InputError(path_, recordField(name, k), "lies outside the records");
            if (!s.records.emplace(k, rec).second) throw InputError(path_, recordField(name, k), "appears twice");
        }
        if (!old_.emplace(name, std::move(s)).second) throw InputError(path_, name, "two sections of that name");
    }
    if (!c.done()) throw InputError(path_, "directory", "has bytes after its last section");
}

std::vector<CacheSectionInfo> CacheFile::sections() const {
    std::vector<CacheSectionInfo> out;
    // A section as it will be written: `s`'s records, and those of `old` it lacks (same key).
    auto info = [](const std::string& name, const Section& s, const Section* old) {
        CacheSectionInfo i{name, s.store, s.key, s.recordWords, 0, 0};
        for (const auto& [k, r] : s.records) ++i.records, i.storedBytes += r.bytes;
        if (old)
            for (const auto& [k, r] : old->records)
                if (!s.records.count(k)) ++i.records, i.storedBytes += r.bytes;
        return i;
    };
    for (const auto& [name, s] : old_) {
        auto n = new_.find(name);
        if (n == new_.end()) {
            out.push_back(info(name, s, nullptr));
            continue;
        }
        const Section& ns = n->second;
        const bool same = ns.store == s.store && ns.key == s.key && ns.recordWords == s.recordWords;
        out.push_back(info(name, ns, same ? &s : nullptr));
    }
    for (const auto& [name, s] : new_)
        if (!old_.count(name)) out.push_back(info(name, s, nullptr));
    return out;
}

bool CacheFile::readRecord(int fd, const std::string& file, const std::string& name, const Section& s,
                           const sparse::BrickKey& k, std::span<uint32_t> out) const {
    auto it = s.records.find(k);
    if (it == s.records.end()) return false;
    std::vector<char> stored(it->second.bytes);
    preadAll(fd, stored.data(), stored.size(), it->second.offset, file);
    if (sparse::format::checksum(stored.data(), stored.size()) != it->second.crc)
        throw InputError(path_, recordField(name, k), "CRC-32 does not match (the cache file is damaged; delete it to recompute)");
    if (!decompressor_) decompressor_.reset(libdeflate_alloc_decompressor());
    if (!decompressor_) throw IoError("reading " + path_ + ": no memory for the decompressor");
    if (libdeflate_deflate_decompress(decompressor_.get(), stored.data(), stored.size(), out.data(), out.size_bytes(),
                                      nullptr) != LIBDEFLATE_SUCCESS)
        throw InputError(path_, recordField(name, k), "does not decompress to " + std::to_string(out.size_bytes()) + " bytes");
    return true;
}

const CacheFile::Section* CacheFile::holder(const std::string& name, uint64_t store, const std::string& key,
                                            const sparse::BrickKey& k, size_t recordWords, bool& thisRun) const {
    auto holds = [&](const std::map<std::string, Section>& sections) -> const Section* {
        auto it = sections.find(name);
        if (it == sections.end()) return nullptr;
        const Section& s = it->second;
        return s.store == store && s.key == key && s.recordWords == recordWords && s.records.count(k) ? &s : nullptr;
    };
    thisRun = true;
    if (const Section* s = holds(new_)) return s;
    thisRun = false;
    return holds(old_);
}

bool CacheFile::holds(const std::string& name, uint64_t store, const std::string& key, const sparse::BrickKey& k,
                      size_t recordWords) const {
    bool thisRun;
    return holder(name, store, key, k, recordWords, thisRun) != nullptr;
}

bool CacheFile::find(const std::string& name, uint64_t store, const std::string& key, const sparse::BrickKey& k,
                     std::span<uint32_t> out) const {
    bool thisRun;
    const Section* s = holder(name, store, key, k, out.size(), thisRun);
    if (!s) return false;
    if (!thisRun) return readRecord(fd_, path_, name, *s, k, out);
    writer_->file.stream().flush();
    return readRecord(writer_->file.descriptor(), path_ + " (being written)", name, *s, k, out);
}

void CacheFile::add(const std::string& name, uint64_t store, const std::string& key, const sparse::BrickKey& k,
                    std::span<const uint32_t> words) try {
    if (!writer_) writer_ = std::make_unique<Writer>(path_);
    Section& s = new_[name];
    // A new key within one run leaves the old key's records unreferenced in
    // the new file; the next commit after this one copies only what the
    // directory names, so they go then.
    if (s.store != store || s.key != key || s.recordWords != words.size()) s = Section{store, key, uint32_t(words.size()), {}};
    if (!compressor_) compressor_.reset(libdeflate_alloc_compressor(kDeflateLevel));
    if (!compressor_) throw IoError("writing " + path_ + ": no memory for the compressor");
    std::vector<char> stored(libdeflate_deflate_compress_bound(compressor_.get(), words.size_bytes()));
    stored.resize(libdeflate_deflate_compress(compressor_.get(), words.data(), words.size_bytes(), stored.data(), stored.size()));
    if (stored.empty()) throw IoError("writing " + path_ + ": DEFLATE failed");
    Record r;
    r.bytes = uint32_t(stored.size());
    r.crc = sparse::format::checksum(stored.data(), stored.size());
    r.offset = writer_->write(stored.data(), stored.size());
    s.records[k] = r;  // computed again in this run: the newer record counts
    ++added_;
} catch (const std::ios_base::failure& e) {
    throw IoError("writing " + path_ + " failed: " + e.what());
}

void CacheFile::commit() try {
    if (!writer_) return;
    // The old records that stay: of sections this run did not touch, and of
    // this run's sections under the same key, the bricks it did not compute.
    std::vector<char> buf;
    for (auto& [name, s] : old_) {
        Section* into = nullptr;
        if (auto n = new_.find(name); n == new_.end()) {
            into = &new_[name];
            *into = Section{s.store, s.key, s.recordWords, {}};
        } else if (n->second.store == s.store && n->second.key == s.key && n->second.recordWords == s.recordWords) {
            into = &n->second;
        }
        if (!into) continue;  // stale: another key
        for (const auto& [k, r] : s.records) {
            if (into->records.count(k)) continue;
            buf.resize(r.bytes);  // copied as stored
            preadAll(fd_, buf.data(), buf.size(), r.offset, path_);
            into->records[k] = Record{writer_->write(buf.data(), buf.size()), r.bytes, r.crc};
        }
    }
    std::ostringstream dir;
    put(dir, uint32_t(new_.size()));
    for (const auto& [name, s] : new_) {
        putText(dir, name);
        put(dir, s.store);
        putText(dir, s.key);
        put(dir, s.recordWords);
        put(dir, uint64_t(s.records.size()));
        for (const auto& [k, r] : s.records) {
            put(dir, k.level);
            put(dir, k.x);
            put(dir, k.y);
            put(dir, k.z);
            put(dir, r.offset);
            put(dir, r.bytes);
            put(dir, r.crc);
        }
    }
    const std::string d = dir.str();
    const uint64_t dirAt = writer_->write(d.data(), d.size());
    std::ostringstream tail;
    put(tail, dirAt);
    put(tail, uint64_t(d.size()));
    put(tail, sparse::format::checksum(d.data(), d.size()));
    put(tail, uint32_t(0));
    tail.write(kEndMagic, sizeof kEndMagic);
    const std::string t = tail.str();
    writer_->write(t.data(), t.size());
    writer_->file.commit();
    writer_.reset();
    new_.clear();
    old_.clear();
    added_ = 0;
    if (fd_ >= 0) ::close(fd_);
    fd_ = ::open(path_.c_str(), O_RDONLY | O_CLOEXEC);
    if (fd_ < 0) throw IoError("cannot open " + path_ + " after writing it: " + std::strerror(errno));
    readDirectory();
} catch (const std::ios_base::failure& e) {
    throw IoError("writing " + path_ + " failed: " + e.what());
}

}  // namespace svi::illumination
