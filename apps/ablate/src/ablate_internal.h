// Private helpers of stereo::ablate: cell (de)serialisation and ordering.
#pragma once

#include <string>

#include "stereo/ablate/ablate.h"

namespace stereo::ablate::internal {

// One cell as a JSON object (numbers round-trip exactly; NaN as "nan"). timing = false leaves
// out seconds and peak_mib.
std::string CellJson(const CellResult& cell, bool timing);
// Reads a cache file written from CellJson(cell, true); FormatError naming the file.
CellResult ReadCellFile(const std::string& path);
// Sorts cells by (dataset, position of the row in run->rows, scene).
void SortCells(AblateRun* run);

}  // namespace stereo::ablate::internal
