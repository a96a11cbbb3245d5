#!/usr/bin/env bash
# The test binaries that CI also builds and runs under AddressSanitizer + UBSan: the fast ones
# that exercise parsers, readers, the nn engine and the SIMD kernels. Prints those that exist in
# the configured build tree given as $1 (default build-asan).
set -euo pipefail
cd "$(dirname "$0")/.."
build="${1:-build-asan}"
# The classical suites included are those whose SIMD kernels read guard lanes or use
# reinterpreting loads (UBSan found a misaligned double load in cbca this way).
candidates=(core_types_test core_volume_buffer_cache_test core_json_test io_test metrics_test spec_test
  datasets_synthetic_test datasets_discover_test
  aggregation_sgm_test aggregation_wta_test aggregation_cbca_test aggregation_scanline_test
  aggregation_cross_support_test costs_pixel_costs_test census_census_costs_test refine_test
  nn_tensor_test nn_grad_check_test nn_ops_grad_test nn_ops_forward_test nn_ops_fast_test nn_ops_fast_elementwise_test
  nn_buffer_pool_test nn_safetensors_test nn_module_test nn_optim_test nn_golden_test nn_ops_guided_test
  nn_op_table_test nn_tape_memory_test lac_ops_test
  nn_kernels_conv_test nn_kernels_gemm_test nn_kernels_workspace_test
  fuzz_replay_json fuzz_replay_pfm fuzz_replay_png16 fuzz_replay_calib fuzz_replay_safetensors
  fuzz_replay_dataset_tree)
available=$(cmake --build "$build" --target help | sed -n 's/^\.\.\. \([A-Za-z0-9_]*\).*/\1/p')
targets=()
for t in "${candidates[@]}"; do
  if grep -qx "$t" <<<"$available"; then targets+=("$t"); fi
done
echo "${targets[*]}"
