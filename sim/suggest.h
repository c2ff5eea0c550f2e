// The known key nearest a mistyped one, for the design readers' "did you mean".
#pragma once

#include <algorithm>
#include <cctype>
#include <set>
#include <string>
#include <vector>

namespace pdamp {

// Edit distance with adjacent transpositions (optimal string alignment), case-insensitive: a
// swapped pair of letters ("cuont") is one edit, as a typist makes it.
inline size_t edit_distance(const std::string& a, const std::string& b) {
  const auto eq = [](char x, char y) {
    return std::tolower(static_cast<unsigned char>(x)) == std::tolower(static_cast<unsigned char>(y));
  };
  std::vector<std::vector<size_t>> d(a.size() + 1, std::vector<size_t>(b.size() + 1));
  for (size_t i = 0; i <= a.size(); ++i) d[i][0] = i;
  for (size_t j = 0; j <= b.size(); ++j) d[0][j] = j;
  for (size_t i = 1; i <= a.size(); ++i)
    for (size_t j = 1; j <= b.size(); ++j) {
      d[i][j] =
          std::min({d[i - 1][j] + 1, d[i][j - 1] + 1, d[i - 1][j - 1] + (eq(a[i - 1], b[j - 1]) ? 0 : 1)});
      if (i > 1 && j > 1 && eq(a[i - 1], b[j - 2]) && eq(a[i - 2], b[j - 1]))
        d[i][j] = std::min(d[i][j], d[i - 2][j - 2] + 1);
    }
  return d[a.size()][b.size()];
}

// The known key nearest `key` within an edit distance of a third of its length (at least 1);
// "" when none is that near. Ties go to the first in order.
inline std::string nearest_key(const std::string& key, const std::set<std::string>& known) {
  const size_t limit = std::max<size_t>(1, key.size() / 3);
  std::string best;
  size_t best_d = limit + 1;
  for (const std::string& k : known) {
    const size_t d = edit_distance(key, k);
    if (d < best_d) best = k, best_d = d;
  }
  return best;
}

// " (did you mean "NAME"?)" for the nearest known key, or "".
inline std::string did_you_mean(const std::string& key, const std::set<std::string>& known) {
  const std::string k = nearest_key(key, known);
  return k.empty() ? "" : " (did you mean \"" + k + "\"?)";
}

}  // namespace pdamp
