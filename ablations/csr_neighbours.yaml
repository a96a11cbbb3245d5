# The paper's Table 2 (LaC, AAAI 2022): CSR with N = 0, 1, 2, 4, 8 neighbours, with the peak
# memory of each (the peak_MiB column; run without --no-timing).
#   stereo ablate ablations/csr_neighbours.yaml
# NEEDS WEIGHTS: one trained network per N (`stereo train`, lac_gwcnet options as below), saved
# as weights/table2/n0.safetensors ... n8.safetensors next to this file. A sweep cannot change
# the weights path per value, so each N is its own variant.
name: csr_neighbours_table2
datasets: [../../shared/data/kitti2015, ../../shared/data/sceneflow]
variants:
  - {label: N=0 (no CSR), spec: "lac_gwcnet(refine=none,weights=weights/table2/n0.safetensors)"}
  - {label: N=1, spec: "lac_gwcnet(refine=csr,n=1,weights=weights/table2/n1.safetensors)"}
  - {label: N=2, spec: "lac_gwcnet(refine=csr,n=2,weights=weights/table2/n2.safetensors)"}
  - {label: N=4, spec: "lac_gwcnet(refine=csr,n=4,weights=weights/table2/n4.safetensors)"}
  - {label: N=8, spec: "lac_gwcnet(refine=csr,n=8,weights=weights/table2/n8.safetensors)"}
