/// @file
/// @brief The registration list: every operator and payload codec of the scan domain, registered
/// explicitly (no static-initialisation tricks), so nothing depends on link order.
#pragma once

#include "engine/registry.h"

namespace rf {

/// Adds the codecs for kScanInfoKind and kImageTileKind and every operator to `registry`. Call
/// once, at start-up. @throw std::logic_error if any of them is already registered.
void registerAllOperators(Registry& registry);

} // namespace rf
