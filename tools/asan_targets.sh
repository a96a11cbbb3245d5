#!/usr/bin/env bash
# The test binaries that CI also builds and runs under AddressSanitizer + UBSan: the fast ones
# that exercise parsers and the nn engine. Prints those that exist in this tree.
set -euo pipefail
cd "$(dirname "$0")/.."
targets=()
for t in core_types_test io_test metrics_test spec_test nn_test nn_kernels_test datasets_test; do
  if grep -qs "stereo_add_test(${t}[ )]" tests/*/CMakeLists.txt; then targets+=("$t"); fi
done
echo "${targets[*]}"
