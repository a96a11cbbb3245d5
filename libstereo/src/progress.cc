#include "stereo/core/progress.h"

#include <algorithm>

namespace stereo {

namespace {
constexpr double kMinStep = 0.01;  // thins reports: a bar has no use for more than ~100
}  // namespace

ProgressCounter::ProgressCounter(const Context& context, int64_t total_units)
    : context_(context), total_(std::max<int64_t>(total_units, 1)), owner_(std::this_thread::get_id()) {}

void ProgressCounter::Add(int64_t units) {
  const int64_t done = done_.fetch_add(units, std::memory_order_relaxed) + units;
  if (!context_.progress || std::this_thread::get_id() != owner_) return;
  const double fraction = std::min(1.0, static_cast<double>(done) / static_cast<double>(total_));
  if (fraction < last_reported_ + kMinStep && !(fraction == 1.0 && last_reported_ < 1.0)) return;
  last_reported_ = fraction;
  context_.progress(fraction);
}

void ProgressCounter::Finish() {
  if (!context_.progress || last_reported_ >= 1.0) return;
  last_reported_ = 1.0;
  context_.progress(1.0);
}

}  // namespace stereo
