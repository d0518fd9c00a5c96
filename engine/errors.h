/// @file
/// @brief The error types every layer throws. Each message starts with a location the user can act
/// on: `file:line:col:` for graphs, `file: offset N:` for binary inputs, `node 'id' (op):` at run time.
#pragma once

#include <cstdint>
#include <stdexcept>
#include <string>

namespace rf {

/// A place in a text file (1-based line and column; 0 = unknown).
struct Location {
    std::string file;
    int line = 0;
    int column = 0;

    /// "file:line:col" (parts that are unknown are left out).
    std::string str() const;
};

/// A graph or configuration that cannot run: bad YAML, unknown op, bad parameter, cycle...
/// what() is "file:line:col: message". Exit code 2.
class GraphError : public std::runtime_error {
public:
    GraphError(Location where, const std::string& message);
    const Location& where() const { return mWhere; }
    const std::string& message() const { return mMessage; }

private:
    Location mWhere;
    std::string mMessage;
};

/// A malformed input file. what() is "file: offset N: message" (or "file:line: message" for text
/// formats, when line > 0). Exit code 1.
class InputError : public std::runtime_error {
public:
    InputError(const std::string& file, std::uint64_t offset, const std::string& message);
    /// For line-oriented text inputs (.aln, PTX).
    static InputError atLine(const std::string& file, int line, const std::string& message);
    const std::string& file() const { return mFile; }

private:
    InputError(const std::string& file, const std::string& what);
    std::string mFile;
};

/// A parameter value that is of the right type but outside what the operator accepts, found while
/// opening a stream. The engine prefixes it with the node. Exit code 2 before work, 1 during it.
class ParamError : public std::runtime_error {
public:
    ParamError(const std::string& param, const std::string& message);
    const std::string& param() const { return mParam; }

private:
    std::string mParam;
};

/// Bad command-line usage. Exit code 2.
class UsageError : public std::runtime_error {
public:
    using std::runtime_error::runtime_error;
};

/// Anything that goes wrong while a graph runs (I/O, budget too small, operator failure).
/// what() is "node 'id' (op): message" when a node is known. Exit code 1.
class RuntimeError : public std::runtime_error {
public:
    using std::runtime_error::runtime_error;
};

/// A spilled block (a temporary of this run) failed its checks when read back. Nothing derived
/// from it was trusted; what it held can be recomputed from the inputs, so `rangeflow run`
/// retries the run once from the journal instead of giving up.
class SpillCorruption : public RuntimeError {
public:
    using RuntimeError::RuntimeError;
};

} // namespace rf
