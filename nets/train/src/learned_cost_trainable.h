// Factory of the learned_cost Trainable (registered in TrainableRegistry::Global()).
#pragma once

#include <memory>

#include "stereo/nn/train/trainable.h"

namespace stereo::nn::train {

std::unique_ptr<Trainable> MakeLearnedCostTrainable(const StageSpec& spec, const TrainConfig& config, uint64_t seed);

}  // namespace stereo::nn::train
