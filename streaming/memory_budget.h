// MemoryBudget: the one ledger every cache and pool allocates through, so the
// program knows its peak accounted bytes and tests can assert it. On lavapipe
// device memory is host memory and is accounted the same way.
#pragma once

#include <cstdint>
#include <map>
#include <mutex>
#include <string>

namespace svi::streaming {

class MemoryBudget {
public:
    /// limitBytes 0: unlimited.
    explicit MemoryBudget(uint64_t limitBytes = 0) : limit_(limitBytes) {}

    /// Accounts `bytes` under `owner`; false (nothing accounted) when it would
    /// exceed the limit.
    bool tryAcquire(uint64_t bytes, const std::string& owner);
    void release(uint64_t bytes, const std::string& owner);

    uint64_t limit() const { return limit_; }
    uint64_t used() const;
    uint64_t peak() const;
    uint64_t available() const;  // limit - used, or UINT64_MAX when unlimited
    std::map<std::string, uint64_t> byOwner() const;

private:
    mutable std::mutex mutex_;
    uint64_t limit_ = 0, used_ = 0, peak_ = 0;
    std::map<std::string, uint64_t> owners_;
};

}  // namespace svi::streaming
