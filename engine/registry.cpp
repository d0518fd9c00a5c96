/// @file
/// @brief Registry lookups.
#include "engine/registry.h"

#include <algorithm>
#include <stdexcept>

namespace rf {

void Registry::addEntry(OperatorEntry entry) {
    if (find(entry.spec.op))
        throw std::logic_error("operator registered twice: " + std::string(entry.spec.op));
    mEntries.push_back(std::move(entry));
}

const OperatorEntry* Registry::find(std::string_view op) const {
    for (const auto& e : mEntries)
        if (e.spec.op == op) return &e;
    return nullptr;
}

std::vector<const OperatorEntry*> Registry::entries() const {
    std::vector<const OperatorEntry*> out;
    for (const auto& e : mEntries) out.push_back(&e);
    std::sort(out.begin(), out.end(),
              [](auto* a, auto* b) { return a->spec.op < b->spec.op; });
    return out;
}

} // namespace rf
