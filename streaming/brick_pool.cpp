#include "streaming/brick_pool.h"

#include <algorithm>
#include <sstream>
#include <stdexcept>

#include "shaders/shared/frame_params.h"

namespace svi::streaming {

PoolLayout computeLayout(uint32_t brickSize, AtlasFormat format, uint64_t wantedSlots, const PoolLimits& limits) {
    PoolLayout l;
    l.brickSize = brickSize;
    l.slotEdge = brickSize + 2;
    l.format = format;
    l.slotStrideWords = uint32_t((l.slotBytes() + 3) / 4);
    const uint32_t perAxis = limits.maxImageDim / l.slotEdge;
    if (perAxis == 0) return l;
    uint32_t maxLog2 = 0;
    while ((2u << maxLog2) <= perAxis) ++maxLog2;
    // The page table has 24 bits for a slot.
    uint64_t slots = std::min<uint64_t>(wantedSlots, gpu::kPageSlotMask - 1);
    uint64_t bytesLimit = limits.maxAllocationBytes;
    if (limits.budgetBytes) bytesLimit = std::min(bytesLimit, limits.budgetBytes);
    slots = std::min<uint64_t>(slots, bytesLimit / l.slotBytes());
    slots = std::min<uint64_t>(slots, (uint64_t(1) << (2 * maxLog2)) * perAxis);
    if (slots == 0) return l;
    // Rows of 32 bytes of slots or more along x: drivers pad image rows
    // (lavapipe: to 64 bytes, slot edges are even), so narrow rows waste
    // memory. Then layers as small as the z axis allows: the last layer is
    // where slots are wasted.
    const uint32_t bpv = format == AtlasFormat::U8 ? 1 : 2;
    uint32_t lx = 0;
    while (lx < maxLog2 && (1u << lx) * bpv < 32 && (uint64_t(1) << lx) < slots) ++lx;
    uint32_t ly = 0;
    while (ly < maxLog2 && (uint64_t(1) << (lx + ly)) * perAxis < slots) ++ly;
    while (lx < maxLog2 && (uint64_t(1) << (lx + ly)) * perAxis < slots) ++lx;
    // Under a budget too small for one such layer, smaller layers.
    while (lx + ly > 0 && bytesLimit / ((uint64_t(1) << (lx + ly)) * l.slotBytes()) == 0) {
        if (ly) --ly;
        else --lx;
    }
    l.log2GridX = lx;
    l.log2GridY = ly;
    const uint64_t layer = uint64_t(1) << (lx + ly);
    uint64_t gz = (slots + layer - 1) / layer;
    if (gz * layer * l.slotBytes() > bytesLimit) gz = bytesLimit / (layer * l.slotBytes());
    l.gridZ = uint32_t(gz);
    l.capacity = uint32_t(gz * layer);
    return l;
}

uint64_t brickKeyHash(const sparse::BrickKey& k) {
    return (uint64_t(k.level) << 60) | (uint64_t(k.z) << 40) | (uint64_t(k.y) << 20) | uint64_t(k.x);
}

BrickPool::BrickPool(const PoolLayout& layout, std::array<uint32_t, 3> pageDims)
    : layout_(layout), pageDims_(pageDims), page_(size_t(pageDims[0]) * pageDims[1] * pageDims[2], 0) {
    // Level l covers 2^l level-0 bricks per axis; the top level has one brick.
    while ((1u << (levels_ - 1)) < std::max({pageDims[0], pageDims[1], pageDims[2]})) ++levels_;
    freeSlots_.reserve(layout.capacity);
    for (uint32_t s = layout.capacity; s-- > 0;) freeSlots_.push_back(s);
}

std::optional<uint32_t> BrickPool::acquire(const sparse::BrickKey& key) {
    uint64_t h = brickKeyHash(key);
    if (keySlots_.count(h)) throw std::logic_error("BrickPool::acquire: brick already resident");
    if (freeSlots_.empty()) return std::nullopt;
    uint32_t s = freeSlots_.back();
    freeSlots_.pop_back();
    keySlots_[h] = s;
    slotKeys_[s] = key;
    return s;
}

void BrickPool::release(const sparse::BrickKey& key) {
    auto it = keySlots_.find(brickKeyHash(key));
    if (it == keySlots_.end()) throw std::logic_error("BrickPool::release: brick not resident");
    uint32_t s = it->second;
    slotKeys_.erase(s);
    keySlots_.erase(it);
    freeSlots_.push_back(s);
    if (!targets_.empty()) {
        refresh(key);  // only the entries key covers can point at its slot
        return;
    }
    for (uint32_t& e : page_)
        if ((e & gpu::kPageSlotMask) == s + 1) e &= ~gpu::kPageSlotMask;
    updateBlend({0, 0, 0}, pageDims_);
}

void BrickPool::keepBlendBit(uint32_t& entry, uint32_t fresh) {
    // updateBlend, which always follows, sets the bit and keeps the count.
    entry = fresh | (entry & gpu::kPageBlendBit);
}

bool BrickPool::needsBlend(uint32_t x, uint32_t y, uint32_t z) const {
    const uint32_t levelBits = gpu::kPageLevelMask << gpu::kPageLevelShift;
    const uint32_t e = page_[pageIndex(x, y, z)];
    for (uint32_t c = 1; c < 8; ++c) {
        const uint32_t nx = x + (c & 1), ny = y + ((c >> 1) & 1), nz = z + (c >> 2);
        if (nx >= pageDims_[0] || ny >= pageDims_[1] || nz >= pageDims_[2]) continue;
        const uint32_t n = page_[pageIndex(nx, ny, nz)];
        if (!(n & gpu::kPageVisibleBit) || !(n & gpu::kPageSlotMask)) continue;
        if ((n & levelBits) != (e & levelBits)) return true;
    }
    return false;
}

void BrickPool::updateBlend(std::array<uint32_t, 3> lo, std::array<uint32_t, 3> hi) {
    for (int a = 0; a < 3; ++a) {
        lo[a] = lo[a] > 0 ? lo[a] - 1 : 0;
        hi[a] = std::min(hi[a], pageDims_[a]);
    }
    for (uint32_t z = lo[2]; z < hi[2]; ++z)
        for (uint32_t y = lo[1]; y < hi[1]; ++y)
            for (uint32_t x = lo[0]; x < hi[0]; ++x) {
                uint32_t& e = page_[pageIndex(x, y, z)];
                const bool was = e & gpu::kPageBlendBit, now = needsBlend(x, y, z);
                blendEntries_ += uint64_t(now) - uint64_t(was);
                e = now ? e | gpu::kPageBlendBit : e & ~gpu::kPageBlendBit;
            }
}

bool BrickPool::mapsOtherLevels(uint32_t level) const {
    for (uint32_t e : page_)
        if ((e & gpu::kPageVisibleBit) && (e & gpu::kPageSlotMask) &&
            ((e >> gpu::kPageLevelShift) & gpu::kPageLevelMask) != level)
            return true;
    return false;
}

void BrickPool::updateBlend(const sparse::BrickKey& key) {
    const auto c = sparse::coveredBricks(key, 0, pageDims_);
    updateBlend(c.lo, c.hi);
}

std::optional<uint32_t> BrickPool::slotOf(const sparse::BrickKey& key) const {
    auto it = keySlots_.find(brickKeyHash(key));
    if (it == keySlots_.end()) return std::nullopt;
    return it->second;
}

std::optional<sparse::BrickKey> BrickPool::keyOfSlot(uint32_t slot) const {
    auto it = slotKeys_.find(slot);
    if (it == slotKeys_.end()) return std::nullopt;
    return it->second;
}

SlotAddress BrickPool::address(uint32_t slot) const {
    const uint32_t E = layout_.slotEdge;
    return {(slot & (layout_.gridX() - 1)) * E, ((slot >> layout_.log2GridX) & (layout_.gridY() - 1)) * E,
            (slot >> (layout_.log2GridX + layout_.log2GridY)) * E};
}

uint32_t BrickPool::entry(std::optional<uint32_t> slot, uint32_t level, bool visible) {
    uint32_t e = (level & gpu::kPageLevelMask) << gpu::kPageLevelShift;
    if (slot) e |= (*slot + 1) & gpu::kPageSlotMask;
    if (visible) e |= gpu::kPageVisibleBit;
    return e;
}

void BrickPool::map(const sparse::BrickKey& key, bool visible) {
    const uint32_t e = entry(slotOf(key), key.level, visible);
    sparse::coveredBricks(key, 0, pageDims_).forEach(
        [&](uint32_t x, uint32_t y, uint32_t z) { keepBlendBit(page_[pageIndex(x, y, z)], e); });
    updateBlend(key);
}

void BrickPool::setTargets(std::vector<uint8_t> targets) {
    if (targets.size() != page_.size()) throw std::logic_error("BrickPool::setTargets: one target per page entry");
    targets_ = std::move(targets);
    for (uint32_t z = 0; z < pageDims_[2]; ++z)
        for (uint32_t y = 0; y < pageDims_[1]; ++y)
            for (uint32_t x = 0; x < pageDims_[0]; ++x) keepBlendBit(page_[pageIndex(x, y, z)], entryFor(x, y, z));
    updateBlend({0, 0, 0}, pageDims_);
}

sparse::BrickKey BrickPool::targetKey(size_t i) const {
    const uint32_t x = uint32_t(i % pageDims_[0]), y = uint32_t(i / pageDims_[0] % pageDims_[1]),
                   z = uint32_t(i / (size_t(pageDims_[0]) * pageDims_[1]));
    const uint32_t l = targets_.empty() || targets_[i] == kInvisible ? 0 : targets_[i];
    return {l, x >> l, y >> l, z >> l};
}

std::optional<sparse::BrickKey> BrickPool::residentKey(size_t i) const {
    uint32_t s = page_.at(i) & gpu::kPageSlotMask;
    if (!s) return std::nullopt;
    return slotKeys_.at(s - 1);
}

uint32_t BrickPool::entryFor(uint32_t x, uint32_t y, uint32_t z) const {
    const uint8_t t = targets_[pageIndex(x, y, z)];
    if (t == kInvisible) return entry(std::nullopt, 0, false);
    for (uint32_t l = t; l < levels_ + 1; ++l) {
        auto s = slotOf({l, x >> l, y >> l, z >> l});
        if (s) return entry(s, l, true) | (l != t ? gpu::kPageRefineBit : 0u);
    }
    return entry(std::nullopt, t, true) | gpu::kPageRefineBit;  // nothing resident: the ray skips it
}

void BrickPool::refresh(const sparse::BrickKey& key) {
    if (targets_.empty()) return;
    sparse::coveredBricks(key, 0, pageDims_).forEach(
        [&](uint32_t x, uint32_t y, uint32_t z) { keepBlendBit(page_[pageIndex(x, y, z)], entryFor(x, y, z)); });
    updateBlend(key);
}

void BrickPool::checkInvariants() const {
    auto fail = [](const std::string& what) { throw std::logic_error("BrickPool invariant: " + what); };
    if (keySlots_.size() != slotKeys_.size()) fail("key and slot maps differ in size");
    if (keySlots_.size() + freeSlots_.size() != layout_.capacity)
        fail("resident (" + std::to_string(keySlots_.size()) + ") + free (" + std::to_string(freeSlots_.size()) +
             ") != capacity (" + std::to_string(layout_.capacity) + ")");
    for (const auto& [h, s] : keySlots_) {
        auto it = slotKeys_.find(s);
        if (it == slotKeys_.end() || brickKeyHash(it->second) != h) fail("slot " + std::to_string(s) + " maps back to another brick");
    }
    std::vector<bool> isFree(layout_.capacity, false);
    for (uint32_t s : freeSlots_) {
        if (s >= layout_.capacity || isFree[s]) fail("free list holds slot " + std::to_string(s) + " twice or out of range");
        if (slotKeys_.count(s)) fail("slot " + std::to_string(s) + " is both free and resident");
        isFree[s] = true;
    }
    for (size_t i = 0; i < page_.size(); ++i) {
        uint32_t e = page_[i];
        uint32_t s = e & gpu::kPageSlotMask;
        if (!s) continue;
        auto it = slotKeys_.find(s - 1);
        if (it == slotKeys_.end()) fail("page entry " + std::to_string(i) + " points to free slot " + std::to_string(s - 1));
        if (it->second.level != ((e >> gpu::kPageLevelShift) & gpu::kPageLevelMask))
            fail("page entry " + std::to_string(i) + " has the wrong level");
    }
    uint64_t blend = 0;
    for (uint32_t z = 0; z < pageDims_[2]; ++z)
        for (uint32_t y = 0; y < pageDims_[1]; ++y)
            for (uint32_t x = 0; x < pageDims_[0]; ++x) {
                const bool bit = page_[pageIndex(x, y, z)] & gpu::kPageBlendBit;
                blend += bit;
                if (bit != needsBlend(x, y, z))
                    fail("page entry " + std::to_string(pageIndex(x, y, z)) + " has the wrong blend bit");
            }
    if (blend != blendEntries_) fail("blend count " + std::to_string(blendEntries_) + ", bits " + std::to_string(blend));
    if (targets_.empty()) return;
    for (uint32_t z = 0; z < pageDims_[2]; ++z)
        for (uint32_t y = 0; y < pageDims_[1]; ++y)
            for (uint32_t x = 0; x < pageDims_[0]; ++x)
                if ((page_[pageIndex(x, y, z)] & ~gpu::kPageBlendBit) != entryFor(x, y, z))
                    fail("page entry " + std::to_string(pageIndex(x, y, z)) +
                         " is not the finest resident ancestor of its target");
}

std::string BrickPool::dumpJson() const {
    std::ostringstream o;
    o << "{\"brickSize\":" << layout_.brickSize << ",\"slotEdge\":" << layout_.slotEdge
      << ",\"format\":\"" << (layout_.format == AtlasFormat::U8 ? "u8" : "u16") << "\",\"slotBytes\":" << layout_.slotBytes()
      << ",\"grid\":[" << layout_.gridX() << "," << layout_.gridY() << "," << layout_.gridZ << "]"
      << ",\"capacity\":" << layout_.capacity << ",\"resident\":" << resident() << ",\"pageDims\":[" << pageDims_[0]
      << "," << pageDims_[1] << "," << pageDims_[2] << "],\"slots\":[";
    std::vector<std::pair<uint32_t, sparse::BrickKey>> slots(slotKeys_.begin(), slotKeys_.end());
    std::sort(slots.begin(), slots.end(), [](const auto& a, const auto& b) { return a.first < b.first; });
    for (size_t i = 0; i < slots.size(); ++i) {
        const auto& [s, k] = slots[i];
        o << (i ? "," : "") << "{\"slot\":" << s << ",\"level\":" << k.level << ",\"brick\":[" << k.x << "," << k.y << ","
          << k.z << "]}";
    }
    o << "]}";
    return o.str();
}

}  // namespace svi::streaming
