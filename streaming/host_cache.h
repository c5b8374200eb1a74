// HostCache: decoded bricks in host memory, in fixed-size slots of one brick
// each (Store::info().brickBytes(), the store's native type), least recently
// used evicted first, filled by asynchronous loader threads calling
// Store::read. Its whole capacity is reserved in the MemoryBudget up front, so
// loading never pushes the ledger past its limit.
//
// A brick in use is pinned (Pin): a pinned slot is never evicted, so a reader
// can hold the 27 bricks of a neighbourhood while the loaders keep working.
// Prefetching is a bounded lookahead: the loaders hold at most maxAhead()
// bricks nobody has asked for yet, so reading ahead never evicts the bricks a
// reader is still using (which it would then read again). prefetchNow()
// queues bricks a reader is about to get() ahead of that lookahead, so that
// the loaders read some of them while the reader reads the others; a reader
// waiting for a brick a loader is reading meanwhile reads such a brick too.
// Bricks that are not stored read as one shared background brick (no slot).
// A brick failing its checksum (svi::CorruptBrick) is reported once, counted
// and remembered as missing: get() returns a Pin with ok() false and callers
// fall back to a coarser level. Never a crash.
#pragma once

#include <condition_variable>
#include <cstdint>
#include <deque>
#include <list>
#include <memory>
#include <mutex>
#include <span>
#include <string>
#include <thread>
#include <unordered_map>
#include <unordered_set>
#include <vector>

#include "sparse/store.h"
#include "streaming/memory_budget.h"

namespace svi::streaming {

/// Thrown when a budget cannot hold what a component needs at the least
/// (the message names the sizes).
class BudgetError : public std::runtime_error {
public:
    using std::runtime_error::runtime_error;
};

/// Fills `out` with the store's background value in its native type.
void fillBackground(const sparse::StoreInfo& info, std::span<std::byte> out);

struct HostCacheStats {
    uint64_t hits = 0, misses = 0, evictions = 0, loads = 0, corrupt = 0;
    uint64_t bytesLoaded = 0;  // decoded brick bytes read from the store
    uint32_t capacity = 0, used = 0;
};

class HostCache {
public:
    /// Fewest slots a cache can work with: one brick and its 26 neighbours
    /// pinned at once by the assembler, plus one slot for a loader.
    static constexpr uint32_t kMinSlots = 28;

    /// Reserves `bytes` (whole slots, at least kMinSlots) under "host brick
    /// cache"; throws BudgetError when the budget cannot give kMinSlots.
    HostCache(const sparse::Store& store, MemoryBudget& budget, uint64_t bytes, unsigned loaderThreads = 1);
    ~HostCache();
    HostCache(const HostCache&) = delete;
    HostCache& operator=(const HostCache&) = delete;

    class Pin {
    public:
        Pin() = default;
        ~Pin() { reset(); }
        Pin(Pin&& o) noexcept { *this = std::move(o); }
        Pin& operator=(Pin&& o) noexcept;
        /// False when the brick is corrupt (data() is then empty).
        bool ok() const { return !data_.empty(); }
        std::span<const std::byte> data() const { return data_; }
        void reset();

    private:
        friend class HostCache;
        HostCache* cache_ = nullptr;
        int32_t slot_ = -1;  // -1: the shared background brick or nothing
        std::span<const std::byte> data_;
    };

    /// The brick, loading it on this thread when it is neither cached nor
    /// being loaded (waits for a loader that already is).
    Pin get(const sparse::BrickKey& key);
    /// Queues `key` for the loader threads unless cached, queued or corrupt.
    void prefetch(const sparse::BrickKey& key);
    /// Queues those of `keys` that are stored and neither cached, being
    /// loaded nor corrupt ahead of every prefetch(), for bricks the caller is
    /// about to get() in this order: the loaders take them from the back.
    void prefetchNow(std::span<const sparse::BrickKey> keys);
    /// Most bricks the loaders read ahead of get() (prefetched, not asked for yet).
    uint32_t maxAhead() const { return maxAhead_; }
    bool cached(const sparse::BrickKey& key) const;
    bool isCorrupt(const sparse::BrickKey& key) const;
    /// Blocks until everything queued is read (the lookahead bound lifted
    /// meanwhile) and no loader is busy.
    void drain();
    /// Blocks until the loaders can read nothing more: nothing queued that
    /// the lookahead allows (the queues empty, or maxAhead() bricks read
    /// ahead) and no loader busy. Reads nothing itself.
    void waitIdle();

    const sparse::Store& store() const { return store_; }
    HostCacheStats stats() const;
    /// Corruption reports, one per brick ("file: brick l/x,y,z fails its checksum").
    std::vector<std::string> corruptReports() const;

    /// Throws std::logic_error naming the broken invariant.
    void checkInvariants() const;
    std::string dumpJson() const;

private:
    enum class State : uint8_t { Empty, Loading, Ready };
    struct Slot {
        sparse::BrickKey key;
        State state = State::Empty;
        uint32_t pins = 0;
        bool ahead = false;  // read by prefetch(), not asked for by get() yet
        std::list<uint32_t>::iterator lru;  // valid when not Empty
    };
    std::byte* slotData(uint32_t s) { return storage_.get() + size_t(s) * brickBytes_; }
    /// A slot for `key`, marked Loading; -1 when every slot is pinned or loading.
    int32_t claimLocked(const sparse::BrickKey& key);
    /// Reads into a claimed slot (unlocked), then marks it Ready or frees it.
    bool load(uint32_t slot, const sparse::BrickKey& key);
    void unpin(int32_t slot);
    void clearAhead(Slot& slot);
    /// Waits on changed_ (the lock held), counted so that notifiers know.
    void waitForChange(std::unique_lock<std::mutex>& lock);
    void notifyWaiters() {
        if (waiting_) changed_.notify_all();
    }
    /// Takes the next queued brick (prefetchNow() first, prefetch() while the
    /// lookahead allows) and reads it on this thread; false when none is due.
    bool loadQueued(std::unique_lock<std::mutex>& lock, bool hintsToo);
    void loaderLoop();

    const sparse::Store& store_;
    const uint64_t brickBytes_;
    Reservation reservation_;
    std::unique_ptr<std::byte[]> storage_;
    std::vector<std::byte> background_;
    mutable std::mutex mutex_;
    // Two conditions, so that the frequent pin and unpin calls wake no
    // thread that is not waiting for them (a wake-up is a system call).
    std::condition_variable changed_;  // a slot became ready or unpinned, a load ended
    std::condition_variable work_;     // loaders: something to read, or stop
    unsigned waiting_ = 0;             // threads waiting on changed_
    std::vector<Slot> slots_;
    std::vector<uint32_t> free_;
    std::list<uint32_t> lru_;  // most recent first
    std::unordered_map<uint64_t, uint32_t> bySlotKey_;
    std::unordered_set<uint64_t> corrupt_;
    std::vector<std::string> reports_;
    std::deque<sparse::BrickKey> queue_;   // prefetch(), oldest first
    std::deque<sparse::BrickKey> urgent_;  // prefetchNow(), next to take first
    std::unordered_set<uint64_t> queued_;  // in either queue (a key may sit in both)
    uint32_t ahead_ = 0;                   // slots with Slot::ahead
    uint32_t maxAhead_ = 0;
    unsigned draining_ = 0;                // drain() calls lifting the lookahead bound
    unsigned busy_ = 0;
    bool stop_ = false;
    HostCacheStats stats_;
    std::vector<std::thread> loaders_;
};

}  // namespace svi::streaming
