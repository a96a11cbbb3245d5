# ad / bt / grad (stereo::costs); adcensus is tested with the Census family in tests/census, whose
# scalar-fallback build also runs these tests.
stereo_add_test(costs_pixel_costs_test SOURCES pixel_costs_test.cc LIBS stereo::costs)
