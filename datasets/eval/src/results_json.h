// Private to the eval engine: the results document shared by results.cc (the file) and
// tables.cc (the same document with a summary appended). Written with stereo/base/json.h.
#pragma once

#include <string>

namespace stereo::eval {

struct EvalRun;
// The results document without its closing brace (RenderTables appends a summary).
std::string ResultsJsonBody(const EvalRun& run);

}  // namespace stereo::eval
