/// @file
/// @brief The process-wide claim table.
#include "operators/support/output_claims.h"

#include "engine/errors.h"

#include <map>
#include <mutex>

namespace rf {

namespace {
std::mutex gMutex;
std::map<std::filesystem::path, std::string> gOwners;
} // namespace

std::filesystem::path claimOutputPath(const std::filesystem::path& path, const std::string& owner,
                                      std::string_view param, std::string_view ownerNoun,
                                      std::string_view hint) {
    const std::filesystem::path key = std::filesystem::absolute(path).lexically_normal();
    const std::lock_guard lock(gMutex);
    const auto [it, isNew] = gOwners.emplace(key, owner);
    if (!isNew) {
        const std::string noun(ownerNoun);
        throw ParamError(std::string(param), "'" + key.string() + "' is already being written for " +
                                                 noun + " '" + it->second + "' (" + noun + " '" +
                                                 owner + "' would overwrite it); " +
                                                 std::string(hint));
    }
    return key;
}

std::filesystem::path resolveOutputPath(std::string_view pattern, std::string_view scanName) {
    std::string path;
    std::size_t from = 0;
    for (std::size_t at; (at = pattern.find(kScanPlaceholder, from)) != std::string_view::npos;
         from = at + kScanPlaceholder.size()) {
        path.append(pattern.substr(from, at - from));
        path.append(scanName);
    }
    path.append(pattern.substr(from));
    return path;
}

void releaseOutputPath(const std::filesystem::path& claimed) {
    const std::lock_guard lock(gMutex);
    gOwners.erase(claimed);
}

} // namespace rf
