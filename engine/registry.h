/// @file
/// @brief Operator name → spec and factory; payload kind → decoder. Filled once by
/// registerAllOperators() in the composition root, then read-only.
#pragma once

#include "engine/chunk.h"
#include "engine/operator.h"

#include <concepts>
#include <functional>
#include <memory>
#include <string>
#include <vector>

namespace rf {

struct OperatorEntry {
    OperatorSpec spec;
    /// Exactly one of these is set: sources have no inputs.
    /// Both throw ParamError when a parameter value is out of range.
    std::function<std::unique_ptr<Operator>(const Params&)> makeOperator;
    std::function<std::unique_ptr<Source>(const Params&)> makeSource;
};

class Registry {
public:
    /// Registers T, which has `static OperatorSpec spec()` and `explicit T(const Params&)`.
    template <class T>
    void add() {
        OperatorEntry entry{T::spec(), {}, {}};
        if constexpr (std::derived_from<T, Source>)
            entry.makeSource = [](const Params& p) { return std::make_unique<T>(p); };
        else
            entry.makeOperator = [](const Params& p) { return std::make_unique<T>(p); };
        addEntry(std::move(entry));
    }
    void addEntry(OperatorEntry entry);

    /// null if unknown.
    const OperatorEntry* find(std::string_view op) const;
    /// All entries sorted by op name.
    std::vector<const OperatorEntry*> entries() const;

    PayloadCodecs& codecs() { return mCodecs; }
    const PayloadCodecs& codecs() const { return mCodecs; }

private:
    std::vector<OperatorEntry> mEntries;
    PayloadCodecs mCodecs;
};

} // namespace rf
