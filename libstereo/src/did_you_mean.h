// Private: "did you mean" suggestions for misspelt stage and option names.
#pragma once

#include <string>
#include <vector>

namespace stereo::internal {

// The candidate closest to `word` by Levenshtein distance if that distance is at most 2 (ties:
// the first such candidate), else "".
std::string ClosestName(const std::string& word, const std::vector<std::string>& candidates);

}  // namespace stereo::internal
