// Factories of the dsr / csr Trainables (registered in TrainableRegistry::Global() as refinements).
#pragma once

#include <memory>

#include "stereo/nn/train/trainable.h"

namespace stereo::nn::train {

std::unique_ptr<Trainable> MakeDsrTrainable(const StageSpec& spec, const PipelineSpec& input, const TrainConfig& config,
                                            uint64_t seed);
std::unique_ptr<Trainable> MakeCsrTrainable(const StageSpec& spec, const PipelineSpec& input, const TrainConfig& config,
                                            uint64_t seed);

}  // namespace stereo::nn::train
