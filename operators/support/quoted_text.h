/// @file
/// @brief Quoting bytes from a malformed input file inside an error message, so that binary junk
/// cannot garble the terminal and a long token cannot flood it.
#pragma once

#include <cstddef>
#include <string>
#include <string_view>

namespace rf {

/// `text` in single quotes, at most `maxChars` of it followed by "..." when cut, bytes outside
/// printable ASCII written as \xNN.
std::string quotedForMessage(std::string_view text, std::size_t maxChars = 24);

} // namespace rf
