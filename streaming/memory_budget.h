// MemoryBudget: the one ledger every cache and pool allocates through, so the
// program knows its peak accounted bytes and tests can assert it. On lavapipe
// device memory is host memory and is accounted the same way.
//
// Owners are names ("device atlas", "host brick cache", ...); byOwner() and
// peakByOwner() say where the bytes went. Reservation is the RAII form: a
// cache reserves its whole capacity once, up front, so it can never push the
// total past the limit later, mid-frame.
#pragma once

#include <cstdint>
#include <map>
#include <mutex>
#include <optional>
#include <string>

namespace svi::streaming {

class MemoryBudget;

/// Bytes held in a MemoryBudget until destroyed (or release()d). Move-only.
class Reservation {
public:
    Reservation() = default;
    Reservation(MemoryBudget& budget, uint64_t bytes, std::string owner)
        : budget_(&budget), bytes_(bytes), owner_(std::move(owner)) {}
    ~Reservation() { release(); }
    Reservation(Reservation&& o) noexcept { *this = std::move(o); }
    Reservation& operator=(Reservation&& o) noexcept;
    Reservation(const Reservation&) = delete;
    Reservation& operator=(const Reservation&) = delete;

    uint64_t bytes() const { return bytes_; }
    const std::string& owner() const { return owner_; }
    void release();

private:
    MemoryBudget* budget_ = nullptr;
    uint64_t bytes_ = 0;
    std::string owner_;
};

class MemoryBudget {
public:
    /// limitBytes 0: unlimited.
    explicit MemoryBudget(uint64_t limitBytes = 0) : limit_(limitBytes) {}
    MemoryBudget(const MemoryBudget&) = delete;
    MemoryBudget& operator=(const MemoryBudget&) = delete;

    /// Accounts `bytes` under `owner`; false (nothing accounted) when it would
    /// exceed the limit.
    bool tryAcquire(uint64_t bytes, const std::string& owner);
    void release(uint64_t bytes, const std::string& owner);
    /// tryAcquire as a Reservation; nothing when it does not fit.
    std::optional<Reservation> reserve(uint64_t bytes, const std::string& owner);

    uint64_t limit() const { return limit_; }
    uint64_t used() const;
    uint64_t peak() const;
    uint64_t available() const;  // limit - used, or UINT64_MAX when unlimited
    std::map<std::string, uint64_t> byOwner() const;
    /// Largest amount each owner held at any time.
    std::map<std::string, uint64_t> peakByOwner() const;

private:
    mutable std::mutex mutex_;
    uint64_t limit_ = 0, used_ = 0, peak_ = 0;
    std::map<std::string, uint64_t> owners_, ownerPeaks_;
};

}  // namespace svi::streaming
