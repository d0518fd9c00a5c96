/// @file
/// @brief Message formatting for the error types.
#include "engine/errors.h"

namespace rf {

std::string Location::str() const {
    std::string s = file;
    if (line > 0) {
        s += ":" + std::to_string(line);
        if (column > 0) s += ":" + std::to_string(column);
    }
    return s;
}

GraphError::GraphError(Location where, const std::string& message)
    : std::runtime_error(where.str().empty() ? message : where.str() + ": " + message),
      mWhere(std::move(where)), mMessage(message) {}

InputError::InputError(const std::string& file, std::uint64_t offset, const std::string& message)
    : std::runtime_error(file + ": offset " + std::to_string(offset) + ": " + message), mFile(file) {}

InputError::InputError(const std::string& file, const std::string& what)
    : std::runtime_error(what), mFile(file) {}

InputError InputError::atLine(const std::string& file, int line, const std::string& message) {
    return InputError(file, file + ":" + std::to_string(line) + ": " + message);
}

ParamError::ParamError(const std::string& param, const std::string& message)
    : std::runtime_error("parameter '" + param + "': " + message), mParam(param) {}

} // namespace rf
