# LaC on the paper's second base network, GA-Net-deep: the components added one at a time.
#   stereo ablate ablations/lac_ganet.yaml
# NEEDS WEIGHTS: every row is a separately trained network (`stereo train` with the same stage
# options, crops multiples of 48; configs/tiny_lac_ganet.yaml shows the form), saved under
# weights/ganet/ next to this file. A missing file fails before any scene runs, naming it.
# Rows: (a) GA-Net-deep as the official code (LGA head); (b) + LSP full multi-level in the cost
# volume; (c) + CSR (N = 2) in place of the LGA head, soft-argmin; (d) (c) + unimodal = LaC.
name: lac_ganet
datasets: [../../shared/data/kitti2015, ../../shared/data/kitti2012, ../../shared/data/sceneflow]
variants:
  - {label: (a) GANet-deep, spec: "ganet_deep(weights=weights/ganet/a.safetensors)"}
  - {label: (b) +LSP full, spec: "ganet_deep(lsp=full,weights=weights/ganet/b.safetensors)"}
  - {label: (c) +LSP full +CSR soft-argmin, spec: "ganet_deep(lsp=full,refine=csr,n=2,weights=weights/ganet/c.safetensors)"}
  - {label: (d) LaC (LSP full +CSR +unimodal), spec: "lac_ganet(weights=weights/ganet/d.safetensors)"}
