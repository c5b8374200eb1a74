// CacheFile: illumination caches kept between runs, in a file beside the
// store they were computed from (docs/store-format.md "Cache files").
//
// A file holds sections, one per cache (its owner name: "lao cache", "pwi
// light cache", ...), each computed under a key: the digest of the store's
// contents and a text naming every other input its values depend on (the
// transfer function's table, the atlas encoding, the technique's parameters,
// the light, the texel format). A section holds one record per brick: the
// brick's cache texels exactly as the update pass wrote them, apron
// included, so a loaded brick renders bit for bit like a computed one
// (DEFLATE-compressed on disk, libdeflate level 1).
//
// A run adds the bricks it computes; commit() writes the new file in place
// of the old (sparse::AtomicFile: never half a file at the path): this run's
// sections, the old records of the same key this run did not compute again,
// and the old sections of caches this run did not touch. A section whose key
// differs from this run's is stale and dropped. Without commit() (an error,
// a killed process) the old file stays as it was.
#pragma once

#include <cstdint>
#include <map>
#include <memory>
#include <span>
#include <string>
#include <tuple>
#include <vector>

#include "sparse/store.h"

struct libdeflate_compressor;
struct libdeflate_decompressor;

namespace svi::illumination {

/// A 64-bit digest of what a store's voxels are: its geometry, type,
/// background, brick size and every stored brick's key and CRC-32 (the
/// checksums the store keeps; no voxel is read). A store converted again
/// from other data gets another digest.
uint64_t storeDigest(const sparse::Store&);

/// FNV-1a, 64 bits, over bytes, continued from `h` (for keys and digests).
uint64_t digestAppend(uint64_t h, const void* data, size_t bytes);
inline constexpr uint64_t kDigestStart = 14695981039346656037ull;

/// The cache file's name beside a store: STEM.svicache for STEM.vdb.
std::string cacheFileBeside(const std::string& storePath);

struct CacheSectionInfo {
    std::string name;      // the cache: "lao cache", "pwi segment cache", ...
    uint64_t store = 0;    // storeDigest() of the store it was computed from
    std::string key;       // the other inputs, as text
    uint32_t recordWords = 0;  // 32-bit words per brick record
    uint64_t records = 0;
    uint64_t storedBytes = 0;  // the records' bytes in the file (compressed)
};

class CacheFile {
public:
    /// Reads the directory of `path` when the file exists (none: an empty
    /// cache file, written at commit). Throws InputError naming the file and
    /// the field when it is not a cache file or its directory is damaged.
    explicit CacheFile(std::string path);
    ~CacheFile();
    CacheFile(const CacheFile&) = delete;
    CacheFile& operator=(const CacheFile&) = delete;

    const std::string& path() const { return path_; }
    /// The sections as they will be after commit() (this run's replace old ones of the same name).
    std::vector<CacheSectionInfo> sections() const;

    /// Reads brick `k`'s record of section `name` into `out` (recordWords
    /// words) when the section holds one under (store, key): this run's
    /// records first, then the old file's. Throws InputError naming the
    /// record when its CRC does not match.
    bool find(const std::string& name, uint64_t store, const std::string& key, const sparse::BrickKey& k,
              std::span<uint32_t> out) const;
    /// Whether find() would find that record (nothing read).
    bool holds(const std::string& name, uint64_t store, const std::string& key, const sparse::BrickKey& k,
               size_t recordWords) const;
    /// Adds brick `k`'s record (written to the new file at once, not held
    /// in memory). A section under another key, or another record size, is
    /// started afresh.
    void add(const std::string& name, uint64_t store, const std::string& key, const sparse::BrickKey& k,
             std::span<const uint32_t> words);
    /// Records added since the last commit.
    uint64_t added() const { return added_; }
    /// Puts the new file in place of the old one (nothing to do when nothing
    /// was added); throws IoError when it cannot be written (the old file unchanged).
    void commit();

private:
    struct KeyLess {
        bool operator()(const sparse::BrickKey& a, const sparse::BrickKey& b) const {
            return std::tie(a.level, a.z, a.y, a.x) < std::tie(b.level, b.z, b.y, b.x);
        }
    };
    struct Record {
        uint64_t offset = 0;  // in its file
        uint32_t bytes = 0;   // stored (DEFLATE) bytes
        uint32_t crc = 0;     // of the stored bytes
    };
    struct Section {
        uint64_t store = 0;
        std::string key;
        uint32_t recordWords = 0;
        std::map<sparse::BrickKey, Record, KeyLess> records;
    };
    struct Writer;

    void readDirectory();
    // The section holding brick k under (store, key): this run's (thisRun) or the old file's; null: none.
    const Section* holder(const std::string& name, uint64_t store, const std::string& key, const sparse::BrickKey& k,
                          size_t recordWords, bool& thisRun) const;
    bool readRecord(int fd, const std::string& file, const std::string& name, const Section&, const sparse::BrickKey&,
                    std::span<uint32_t> out) const;

    std::string path_;
    int fd_ = -1;                              // the old file, open for reading (-1: none)
    std::map<std::string, Section> old_;       // its directory
    std::map<std::string, Section> new_;       // this run's sections, in writer_'s file
    std::unique_ptr<Writer> writer_;
    struct FreeCompressor {
        void operator()(libdeflate_compressor* c) const;
    };
    std::unique_ptr<libdeflate_compressor, FreeCompressor> compressor_;
    struct FreeDecompressor {
        void operator()(libdeflate_decompressor* d) const;
    };
    mutable std::unique_ptr<libdeflate_decompressor, FreeDecompressor> decompressor_;  // made on the first read
    uint64_t added_ = 0;
};

}  // namespace svi::illumination
