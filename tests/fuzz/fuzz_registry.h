/// @file
/// @brief The operators graph fuzz targets load graphs against: a source, filters, a two-input
/// and a two-output op and a sink, between them declaring every parameter type (with ranges and
/// choices), so the loader's every path is reachable without linking the real operators.
///
///   src     source -> out: tile; path (string, required), pattern (string: ramp|noise, ramp)
///   half    in: tile -> out: tile; step (integer 1..100, 2)
///   affine  in: tile -> out: tile; matrix (list of numbers, required), scale (number 0..10, 1)
///   cache   in: tile -> out: tile; budget (byte size >= 4096, 1MiB), verbose (boolean, false),
///           tags (list of strings: a|b|c, [])
///   merge   a: tile, b: tile -> out: tile
///   edger   in: tile -> out: tile, edges: mesh
///   sink    in: tile (serial); path (string, required)
#pragma once

#include "engine/registry.h"

namespace rf::fuzz {

const Registry& fuzzRegistry();

} // namespace rf::fuzz
