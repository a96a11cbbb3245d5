// Cross-shaped adaptive support regions: they live in stereo::support (stereo/support/cross_arms.h)
// so that refinement (region voting) uses them without linking the aggregation stages; the names
// stay available here for cbca and existing code.
#pragma once

#include "stereo/support/cross_arms.h"

namespace stereo::aggregation {

using support::ComputeCrossArms;
using support::CrossArmOptions;
using support::CrossArms;

}  // namespace stereo::aggregation
