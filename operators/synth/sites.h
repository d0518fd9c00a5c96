/// @file
/// @brief The built-in scenes synth scans, by name: the intact temple, and the same temple ruined
/// on a site with rubble and a neighbouring building, as the seed's real one is (§3.1).
#pragma once

#include "operators/synth/scene.h"

#include <optional>
#include <string_view>

namespace rf::synth {

/// The names synth's --site takes, for help and error texts: "temple, ruins".
std::string_view siteNames();

/// True for a name makeSite knows, without building its scene.
bool isSite(std::string_view name);

/// The scene of a site: "temple" is Scene::makeDefault(); "ruins" is makeRuins().
/// nullopt for any other name.
std::optional<Scene> makeSite(std::string_view name);

/// The default temple as a ruin, so that no rigid motion but the identity maps the site onto
/// itself: the intact temple is the same turned by 180° about z, and its colonnades repeat every
/// 2 m, so scans of it match each other turned or shifted (registration without pre-alignment
/// cannot tell such poses apart, and neither can anyone). The ruin keeps the platform and the
/// default's block, and:
/// - 8 of the 46 columns are gone and 8 stand broken at 2.6–8.3 m;
/// - the cella walls stand in pieces of different heights, and a stub of a west cross wall;
/// - 8 blocks of rubble, 0.5–1.4 m high, lie on the ground between the platform and the ring
///   of scanner positions the tests and bench use (every one of them stays in free space);
/// - a neighbouring building, 6 × 4 × 5 m, stands north-west at x ∈ [-31, -25], y ∈ [17, 21].
/// bounds() = [-31, 20.3] × [-15, 21] × [0, 9.5].
Scene makeRuins();

} // namespace rf::synth
