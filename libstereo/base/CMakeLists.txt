# stereo::base — what every library of the toolkit needs and nothing more: errors, the SIMD level
# (cpuid + STEREO_SIMD), the one parallel-for, atomic writes, the strict JSON reader/writer and
# the recycling buffer allocator with its memory budget. No OpenCV: stereo::nn builds on this, not on stereo::core.
stereo_add_library(NAME stereo_base ALIAS base
  SOURCES
    src/atomic_write.cc
    src/buffer_allocator.cc
    src/json.cc
    src/parallel.cc
    src/simd.cc
  DEPS TBB::tbb Threads::Threads)
