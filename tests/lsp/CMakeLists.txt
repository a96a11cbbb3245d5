stereo_add_test(lsp_cost_test SOURCES lsp_cost_test.cc LIBS stereo::lsp_cost)
# The references sum in the library's order; no fused multiply-adds on either side.
target_compile_options(lsp_cost_test PRIVATE -ffp-contract=off)
