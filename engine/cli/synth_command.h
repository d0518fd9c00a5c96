/// @file
/// @brief `rangeflow synth`: writes a synthetic panoramic range scan of the built-in temple scene
/// (operators/synth/scene.h) as a PFM file plus its sidecar, streaming row bands so memory stays
/// at one band (at most 64 rows, at most 32 MiB) whatever the image size.
#pragma once

#include <ostream>
#include <string>
#include <vector>

namespace rf {

/// Runs `rangeflow synth ARGS...`.
/// @param args the words after `synth` (flags and values; `--flag value` or `--flag=value`).
/// @param out receives --help text and the final summary line
///        ("wrote FILE.pfm: W×H, N points, R returns, in S s").
/// @param err receives error messages, and a one-line updating percentage when it is std::cerr
///        and stderr is a terminal.
/// @return 0 on success, 2 for bad usage (the message names the flag and what is valid),
///         1 for a failure while running (e.g. the output cannot be written).
int runSynthCommand(const std::vector<std::string>& args, std::ostream& out, std::ostream& err);

} // namespace rf
