#include "streaming/host_cache.h"

#include <algorithm>
#include <cstring>
#include <sstream>
#include <stdexcept>

#include "sparse/errors.h"
#include "streaming/brick_pool.h"

namespace svi::streaming {

namespace {
template <class T>
void fillAs(double v, std::span<std::byte> out) {
    const T t = T(v);
    for (size_t i = 0; i + sizeof(T) <= out.size(); i += sizeof(T)) std::memcpy(out.data() + i, &t, sizeof(T));
}
}  // namespace

void fillBackground(const sparse::StoreInfo& info, std::span<std::byte> out) {
    sparse::withValueType(info.type, [&](auto tag) { fillAs<decltype(tag)>(info.background, out); });
}

HostCache::Pin& HostCache::Pin::operator=(Pin&& o) noexcept {
    if (this != &o) {
        reset();
        cache_ = o.cache_;
        slot_ = o.slot_;
        data_ = o.data_;
        o.cache_ = nullptr;
        o.slot_ = -1;
        o.data_ = {};
    }
    return *this;
}

void HostCache::Pin::reset() {
    if (cache_ && slot_ >= 0) cache_->unpin(slot_);
    cache_ = nullptr;
    slot_ = -1;
    data_ = {};
}

HostCache::HostCache(const sparse::Store& store, MemoryBudget& budget, uint64_t bytes, unsigned loaderThreads)
    : store_(store), brickBytes_(store.info().brickBytes()) {
    // One brick more than the slots: the shared background brick.
    const uint64_t slots = bytes / brickBytes_ > 0 ? bytes / brickBytes_ - 1 : 0;
    if (slots < kMinSlots)
        throw BudgetError("host brick cache: " + sparse::formatBytes(bytes) + " holds " + std::to_string(slots) +
                          " bricks of " + sparse::formatBytes(brickBytes_) + ", at least " +
                          std::to_string(kMinSlots) + " are needed");
    const uint64_t total = (slots + 1) * brickBytes_;
    auto r = budget.reserve(total, "host brick cache");
    if (!r)
        throw BudgetError("host brick cache: " + sparse::formatBytes(total) + " do not fit the memory budget (" +
                          sparse::formatBytes(budget.available()) + " of " + sparse::formatBytes(budget.limit()) +
                          " left)");
    reservation_ = std::move(*r);
    // Not value-initialised: pages become resident as slots fill, never
    // beyond the reservation.
    storage_.reset(new std::byte[size_t(slots) * brickBytes_]);
    background_.resize(brickBytes_);
    fillBackground(store.info(), background_);
    slots_.resize(size_t(slots));
    for (uint32_t s = uint32_t(slots); s-- > 0;) free_.push_back(s);
    stats_.capacity = uint32_t(slots);
    // An eighth of the slots: enough to keep the loaders busy while a reader
    // assembles, small against the neighbourhoods a reader keeps using.
    maxAhead_ = std::clamp<uint32_t>(uint32_t(slots / 8), 2, 256);
    for (unsigned i = 0; i < loaderThreads; ++i) loaders_.emplace_back([this] { loaderLoop(); });
}

HostCache::~HostCache() {
    {
        std::lock_guard lock(mutex_);
        stop_ = true;
        queue_.clear();
        urgent_.clear();
        queued_.clear();
    }
    changed_.notify_all();
    work_.notify_all();
    for (auto& t : loaders_) t.join();
}

int32_t HostCache::claimLocked(const sparse::BrickKey& key) {
    uint32_t s;
    if (!free_.empty()) {
        s = free_.back();
        free_.pop_back();
    } else {
        auto it = std::find_if(lru_.rbegin(), lru_.rend(), [&](uint32_t c) {
            return slots_[c].pins == 0 && slots_[c].state == State::Ready;
        });
        if (it == lru_.rend()) return -1;
        s = *it;
        bySlotKey_.erase(brickKeyHash(slots_[s].key));
        lru_.erase(slots_[s].lru);
        clearAhead(slots_[s]);
        stats_.evictions++;
    }
    Slot& slot = slots_[s];
    slot.key = key;
    slot.state = State::Loading;
    slot.pins = 0;
    lru_.push_front(s);
    slot.lru = lru_.begin();
    bySlotKey_[brickKeyHash(key)] = s;
    return int32_t(s);
}

bool HostCache::load(uint32_t s, const sparse::BrickKey& key) {
    std::string error;
    try {
        store_.read(key, std::span<std::byte>(slotData(s), brickBytes_));
    } catch (const CorruptBrick& e) {
        error = e.what();
    }
    std::lock_guard lock(mutex_);
    Slot& slot = slots_[s];
    if (error.empty()) {
        slot.state = State::Ready;
        stats_.loads++;
        stats_.bytesLoaded += brickBytes_;
    } else {
        bySlotKey_.erase(brickKeyHash(key));
        lru_.erase(slot.lru);
        clearAhead(slot);
        slot.state = State::Empty;
        slot.pins = 0;
        free_.push_back(s);
        if (corrupt_.insert(brickKeyHash(key)).second) {
            reports_.push_back(error);
            stats_.corrupt++;
        }
    }
    notifyWaiters();
    return error.empty();
}

HostCache::Pin HostCache::get(const sparse::BrickKey& key) {
    Pin pin;
    if (!store_.stats(key)) {
        pin.data_ = background_;  // immutable after construction
        return pin;
    }
    const uint64_t h = brickKeyHash(key);
    std::unique_lock lock(mutex_);
    for (;;) {
        if (corrupt_.count(h)) return pin;
        auto it = bySlotKey_.find(h);
        if (it != bySlotKey_.end()) {
            Slot& slot = slots_[it->second];
            if (slot.state == State::Ready) {
                slot.pins++;
                lru_.splice(lru_.begin(), lru_, slot.lru);
                clearAhead(slot);
                stats_.hits++;
                pin.cache_ = this;
                pin.slot_ = int32_t(it->second);
                pin.data_ = std::span<const std::byte>(slotData(it->second), brickBytes_);
                return pin;
            }
            // A loader is reading it: read a queued brick meanwhile (one
            // the caller wants next, else one within the lookahead), so
            // that this thread's core keeps reading too; else wait.
            if (!loadQueued(lock, /*hintsToo=*/true)) waitForChange(lock);
            continue;
        }
        int32_t s = claimLocked(key);
        if (s < 0) {
            waitForChange(lock);  // every slot pinned or loading: wait for one
            continue;
        }
        stats_.misses++;
        slots_[size_t(s)].pins = 1;  // pinned while loading, so no one evicts it
        lock.unlock();
        bool ok = load(uint32_t(s), key);
        lock.lock();
        if (!ok) return pin;
        pin.cache_ = this;
        pin.slot_ = s;
        pin.data_ = std::span<const std::byte>(slotData(uint32_t(s)), brickBytes_);
        return pin;
    }
}

void HostCache::unpin(int32_t s) {
    std::lock_guard lock(mutex_);
    Slot& slot = slots_[size_t(s)];
    if (slot.pins == 0) throw std::logic_error("HostCache: unpinning an unpinned slot");
    slot.pins--;
    if (slot.pins == 0) notifyWaiters();
}

void HostCache::waitForChange(std::unique_lock<std::mutex>& lock) {
    ++waiting_;
    changed_.wait(lock);
    --waiting_;
}

void HostCache::clearAhead(Slot& slot) {
    if (!slot.ahead) return;
    slot.ahead = false;
    if (ahead_-- == maxAhead_) work_.notify_all();  // the lookahead has room again
}

void HostCache::prefetch(const sparse::BrickKey& key) {
    if (!store_.stats(key)) return;
    const uint64_t h = brickKeyHash(key);
    {
        std::lock_guard lock(mutex_);
        if (stop_ || loaders_.empty() || corrupt_.count(h) || bySlotKey_.count(h) || !queued_.insert(h).second) return;
        queue_.push_back(key);
    }
    work_.notify_one();
}

void HostCache::prefetchNow(std::span<const sparse::BrickKey> keys) {
    bool queued = false;
    {
        std::lock_guard lock(mutex_);
        if (stop_ || loaders_.empty()) return;
        for (const auto& key : keys) {
            const uint64_t h = brickKeyHash(key);
            if (corrupt_.count(h) || bySlotKey_.count(h) || !store_.stats(key)) continue;
            queued_.insert(h);  // may also wait in queue_: whichever is taken first reads it
            urgent_.push_front(key);
            queued = true;
        }
    }
    if (queued) work_.notify_all();
}

bool HostCache::loadQueued(std::unique_lock<std::mutex>& lock, bool hintsToo) {
    while (!urgent_.empty() || (hintsToo && !queue_.empty() && (ahead_ < maxAhead_ || draining_ > 0))) {
        const bool hint = urgent_.empty();
        auto& q = hint ? queue_ : urgent_;
        const sparse::BrickKey key = q.front();
        q.pop_front();
        const uint64_t h = brickKeyHash(key);
        if (!queued_.erase(h)) continue;  // taken from the other queue already
        if (bySlotKey_.count(h) || corrupt_.count(h)) continue;
        const int32_t s = claimLocked(key);
        if (s < 0) continue;  // all slots in use: a prefetch is only a hint
        stats_.misses++;
        if (hint) {
            slots_[size_t(s)].ahead = true;
            ++ahead_;
        }
        ++busy_;
        lock.unlock();
        load(uint32_t(s), key);
        lock.lock();
        --busy_;
        notifyWaiters();
        return true;
    }
    return false;
}

void HostCache::loaderLoop() {
    std::unique_lock lock(mutex_);
    for (;;) {
        work_.wait(lock, [&] {
            return stop_ || !urgent_.empty() || (!queue_.empty() && (ahead_ < maxAhead_ || draining_ > 0));
        });
        if (stop_) return;
        // Nothing due (every queued brick cached meanwhile): drain() may be waiting.
        if (!loadQueued(lock, /*hintsToo=*/true)) notifyWaiters();
    }
}

void HostCache::drain() {
    std::unique_lock lock(mutex_);
    ++draining_;
    work_.notify_all();
    while (!stop_ && !(queue_.empty() && urgent_.empty() && busy_ == 0)) waitForChange(lock);
    --draining_;
}

void HostCache::waitIdle() {
    std::unique_lock lock(mutex_);
    while (!stop_ && !(busy_ == 0 && urgent_.empty() && (queue_.empty() || (ahead_ >= maxAhead_ && draining_ == 0))))
        waitForChange(lock);
}

bool HostCache::cached(const sparse::BrickKey& key) const {
    std::lock_guard lock(mutex_);
    auto it = bySlotKey_.find(brickKeyHash(key));
    return it != bySlotKey_.end() && slots_[it->second].state == State::Ready;
}

bool HostCache::isCorrupt(const sparse::BrickKey& key) const {
    std::lock_guard lock(mutex_);
    return corrupt_.count(brickKeyHash(key)) != 0;
}

HostCacheStats HostCache::stats() const {
    std::lock_guard lock(mutex_);
    HostCacheStats s = stats_;
    s.used = uint32_t(bySlotKey_.size());
    return s;
}

std::vector<std::string> HostCache::corruptReports() const {
    std::lock_guard lock(mutex_);
    return reports_;
}

void HostCache::checkInvariants() const {
    std::lock_guard lock(mutex_);
    auto fail = [](const std::string& w) { throw std::logic_error("HostCache invariant: " + w); };
    if (bySlotKey_.size() + free_.size() != slots_.size())
        fail("cached (" + std::to_string(bySlotKey_.size()) + ") + free (" + std::to_string(free_.size()) +
             ") != slots (" + std::to_string(slots_.size()) + ")");
    if (lru_.size() != bySlotKey_.size()) fail("LRU list and key map differ in size");
    uint32_t ahead = 0;
    for (const Slot& s : slots_) {
        if (s.ahead && s.state == State::Empty) fail("an empty slot is marked as read ahead");
        ahead += s.ahead ? 1 : 0;
    }
    if (ahead != ahead_) fail("read-ahead count " + std::to_string(ahead_) + " but " + std::to_string(ahead) + " slots");
    for (const auto& [h, s] : bySlotKey_) {
        if (s >= slots_.size() || slots_[s].state == State::Empty) fail("key maps to empty slot " + std::to_string(s));
        if (brickKeyHash(slots_[s].key) != h) fail("slot " + std::to_string(s) + " holds another brick");
    }
    std::vector<bool> seen(slots_.size(), false);
    for (uint32_t s : free_) {
        if (s >= slots_.size() || seen[s] || slots_[s].state != State::Empty)
            fail("free list holds slot " + std::to_string(s) + " twice or in use");
        seen[s] = true;
    }
}

std::string HostCache::dumpJson() const {
    std::lock_guard lock(mutex_);
    std::ostringstream o;
    o << "{\"brickBytes\":" << brickBytes_ << ",\"capacity\":" << slots_.size() << ",\"cached\":" << bySlotKey_.size()
      << ",\"hits\":" << stats_.hits << ",\"misses\":" << stats_.misses << ",\"evictions\":" << stats_.evictions
      << ",\"corrupt\":" << stats_.corrupt << ",\"lru\":[";
    bool first = true;
    for (uint32_t s : lru_) {
        const Slot& sl = slots_[s];
        o << (first ? "" : ",") << "{\"slot\":" << s << ",\"level\":" << sl.key.level << ",\"brick\":[" << sl.key.x
          << "," << sl.key.y << "," << sl.key.z << "],\"pins\":" << sl.pins
          << ",\"state\":\"" << (sl.state == State::Ready ? "ready" : "loading") << "\"}";
        first = false;
    }
    o << "]}";
    return o.str();
}

}  // namespace svi::streaming
