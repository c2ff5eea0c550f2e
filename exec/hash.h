// The one hash: FNV-1a, 64 bits, stable across platforms and standard libraries (std::hash is
// neither). Checkpoints, journals, study files and reports name their inputs by it.
#pragma once

#include <cstdint>
#include <string_view>

namespace pdamp {

// The offset basis the tool's files are keyed by (it differs from FNV's published
// 14695981039346656037 in its last digit; changing it would orphan every study file and checkpoint).
inline constexpr std::uint64_t kFnvOffset = 1469598103934665603ULL;

constexpr std::uint64_t fnv1a(std::string_view bytes, std::uint64_t h = kFnvOffset) {
  for (unsigned char c : bytes) h = (h ^ c) * 1099511628211ULL;
  return h;
}

}  // namespace pdamp
