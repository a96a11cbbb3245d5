// Registration of the learned stages (the networks), called by RegisterBuiltinStages().
#pragma once

#include "stereo/core/registry.h"

namespace stereo::nn {

void RegisterLearnedStages(StageRegistry* registry);

}  // namespace stereo::nn
