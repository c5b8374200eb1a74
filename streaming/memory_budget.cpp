#include "streaming/memory_budget.h"

#include <limits>
#include <stdexcept>

namespace svi::streaming {

Reservation& Reservation::operator=(Reservation&& o) noexcept {
    if (this != &o) {
        release();
        budget_ = o.budget_;
        bytes_ = o.bytes_;
        owner_ = std::move(o.owner_);
        o.budget_ = nullptr;
        o.bytes_ = 0;
    }
    return *this;
}

void Reservation::release() {
    if (budget_ && bytes_) budget_->release(bytes_, owner_);
    budget_ = nullptr;
    bytes_ = 0;
}

bool MemoryBudget::tryAcquire(uint64_t bytes, const std::string& owner) {
    std::lock_guard lock(mutex_);
    if (limit_ != 0 && used_ + bytes > limit_) return false;
    used_ += bytes;
    uint64_t& o = owners_[owner];
    o += bytes;
    uint64_t& op = ownerPeaks_[owner];
    if (o > op) op = o;
    if (used_ > peak_) peak_ = used_;
    return true;
}

std::optional<Reservation> MemoryBudget::reserve(uint64_t bytes, const std::string& owner) {
    if (!tryAcquire(bytes, owner)) return std::nullopt;
    return Reservation(*this, bytes, owner);
}

void MemoryBudget::release(uint64_t bytes, const std::string& owner) {
    std::lock_guard lock(mutex_);
    auto it = owners_.find(owner);
    if (it == owners_.end() || it->second < bytes || used_ < bytes)
        throw std::logic_error("MemoryBudget: " + owner + " releases " + std::to_string(bytes) +
                               " bytes it does not hold");
    it->second -= bytes;
    used_ -= bytes;
    if (it->second == 0) owners_.erase(it);
}

uint64_t MemoryBudget::used() const { std::lock_guard lock(mutex_); return used_; }
uint64_t MemoryBudget::peak() const { std::lock_guard lock(mutex_); return peak_; }
uint64_t MemoryBudget::available() const {
    std::lock_guard lock(mutex_);
    return limit_ == 0 ? std::numeric_limits<uint64_t>::max() : limit_ - used_;
}
std::map<std::string, uint64_t> MemoryBudget::byOwner() const { std::lock_guard lock(mutex_); return owners_; }
std::map<std::string, uint64_t> MemoryBudget::peakByOwner() const { std::lock_guard lock(mutex_); return ownerPeaks_; }

}  // namespace svi::streaming
