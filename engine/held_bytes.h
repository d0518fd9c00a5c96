/// @file
/// @brief HeldBytes: a reservation that follows what some buffers hold, for memory a job cannot
/// refuse once it runs (the record a checkpoint reader or writer is working on, a spill block).
#pragma once

#include "engine/memory_budget.h"

#include <cstddef>
#include <cstdint>
#include <functional>
#include <memory>

namespace rf {

/// Keeps reservations equal to the last figure it was given (set()). They come, in this order,
/// from what its owner lent it (lend(): room the scheduler reserved before the job started, so
/// nothing is taken while the job runs), from the budget's room for jobs (ReservePriority::Work),
/// and, only when the budget has no room left, from an overdraft (MemoryBudget::reserveOverdraft):
/// the bytes exist either way, and going over the limit holds every other reservation back until
/// they are given back. Shrinking gives back the overdraft first. Not thread-safe: one owner
/// updates it.
class HeldBytes {
public:
    HeldBytes(MemoryBudget& budget, std::size_t tag) : mBudget(&budget), mTag(tag) {}
    void set(std::uint64_t bytes);
    std::uint64_t bytes() const { return mFigure; }
    /// Of bytes(), what is held past the budget's limit now.
    std::uint64_t overdraftBytes() const { return mOverdraft.bytes(); }

    /// Takes `room` (retagged to this tag) to cover bytes() before the budget is asked. Loans
    /// that are not returned in between must be of one class (Reservation::absorb).
    void lend(Reservation room);
    /// Gives back what lend() took, less what bytes() still needs (kept from the loan, then from
    /// the budget).
    Reservation takeBack();

    /// A sink for what a checkpoint reader's or writer's buffers hold (BufferBytesSink) that sets
    /// `held`, which it keeps alive.
    static std::function<void(std::uint64_t bytes)> sinkOf(std::shared_ptr<HeldBytes> held);
    /// sinkOf() a new HeldBytes in `budget` under `tag`, released with the last copy of the sink.
    static std::function<void(std::uint64_t bytes)> sinkIn(MemoryBudget& budget, std::size_t tag);

private:
    void cover();

    MemoryBudget* mBudget;
    std::size_t mTag;
    std::uint64_t mFigure = 0;
    Reservation mLent, mWork, mOverdraft;
};

/// What happens to the figure when a loan ends: KeepFigure leaves it held (by what takeBack()
/// keeps), for buffers that outlive the scope; ReleaseFigure sets it to 0 first, for buffers the
/// scope freed, so the whole loan comes back and nothing is reserved again on the way out.
enum class LoanEnd { KeepFigure, ReleaseFigure };

/// Lends `room` to `held` for a scope and puts what comes back into `room` when it ends (also by
/// an exception).
class HeldBytesLoan {
public:
    HeldBytesLoan(HeldBytes& held, Reservation& room, LoanEnd end = LoanEnd::KeepFigure)
        : mHeld(held), mRoom(room), mEnd(end) {
        mHeld.lend(std::move(mRoom));
    }
    ~HeldBytesLoan() {
        if (mEnd == LoanEnd::ReleaseFigure) mHeld.set(0);
        mRoom = mHeld.takeBack();
    }
    HeldBytesLoan(const HeldBytesLoan&) = delete;
    HeldBytesLoan& operator=(const HeldBytesLoan&) = delete;

private:
    HeldBytes& mHeld;
    Reservation& mRoom;
    LoanEnd mEnd;
};

} // namespace rf
