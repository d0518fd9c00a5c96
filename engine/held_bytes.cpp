/// @file
/// @brief HeldBytes.
#include "engine/held_bytes.h"

#include <algorithm>

namespace rf {

namespace {

/// `into` takes `more` (of the same budget, tag and class) over.
void add(Reservation& into, Reservation more) {
    if (!more.isValid()) return;
    if (into.isValid())
        into.absorb(std::move(more));
    else
        into = std::move(more);
}

} // namespace

void HeldBytes::set(std::uint64_t bytes) {
    mFigure = bytes;
    cover();
}

void HeldBytes::cover() {
    const std::uint64_t lent = mLent.bytes();
    const std::uint64_t need = mFigure > lent ? mFigure - lent : 0;
    std::uint64_t own = mWork.bytes() + mOverdraft.bytes();
    if (need < own) {
        const std::uint64_t drop = own - need;
        const std::uint64_t fromOverdraft = std::min(drop, mOverdraft.bytes());
        mOverdraft.shrinkTo(mOverdraft.bytes() - fromOverdraft);
        mWork.shrinkTo(mWork.bytes() - (drop - fromOverdraft));
        return;
    }
    if (need == own) return;
    const std::uint64_t more = need - own;
    Reservation room = Reservation::tryMake(*mBudget, more, ReservePriority::Work, mTag);
    if (room.isValid())
        add(mWork, std::move(room));
    else
        add(mOverdraft, Reservation::overdraft(*mBudget, more, mTag));
}

void HeldBytes::lend(Reservation room) {
    if (room.isValid()) room.retag(mTag);
    add(mLent, std::move(room));
    cover();
}

Reservation HeldBytes::takeBack() {
    Reservation lent = std::move(mLent);
    mLent = Reservation{};
    // What the buffers keep after the loan is kept from it: already reserved, never refused.
    const std::uint64_t own = mWork.bytes() + mOverdraft.bytes();
    if (mFigure > own && lent.isValid()) {
        const std::uint64_t keep = std::min(mFigure - own, lent.bytes());
        if (lent.reservedAs() == MemoryClass::Work && keep > 0) add(mWork, lent.split(keep));
    }
    cover();
    return lent;
}

std::function<void(std::uint64_t)> HeldBytes::sinkOf(std::shared_ptr<HeldBytes> held) {
    return [held = std::move(held)](std::uint64_t bytes) { held->set(bytes); };
}

std::function<void(std::uint64_t)> HeldBytes::sinkIn(MemoryBudget& budget, std::size_t tag) {
    return sinkOf(std::make_shared<HeldBytes>(budget, tag));
}

} // namespace rf
