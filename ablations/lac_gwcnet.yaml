# The paper's Table 3 (LaC, AAAI 2022): GwcNet with LaC's components added one at a time.
#   stereo ablate ablations/lac_gwcnet.yaml
# NEEDS WEIGHTS: every row is a separately trained network. Train each with `stereo train` (the
# lac_gwcnet stage options below are the model options; the trainer takes the same ones) and save
# them under weights/table3/ next to this file, or edit the paths. A missing file fails before any
# scene runs, naming it. The weights file's bytes are part of every cell's cache key, so
# retrained weights are never mixed up with old results.
# Rows (our reading of Table 3): (a) GwcNet, soft-argmin over all bins; (b) + unimodal
# regression; (c) + LSP single-scale (dilation 1); (d) + LSP single-level fused; (e) + LSP full
# multi-level; (f) (e) + DSR; (g) (e) + CSR, full soft-argmin; (h) (e) + CSR + unimodal = LaC.
name: lac_gwcnet_table3
datasets: [../../shared/data/kitti2015, ../../shared/data/kitti2012, ../../shared/data/sceneflow]
variants:
  - {label: (a) GwcNet, spec: "lac_gwcnet(lsp=none,refine=none,unimodal=false,weights=weights/table3/a.safetensors)"}
  - {label: (b) +unimodal, spec: "lac_gwcnet(lsp=none,refine=none,unimodal=true,weights=weights/table3/b.safetensors)"}
  - {label: (c) +LSP ss, spec: "lac_gwcnet(lsp=ss,refine=none,unimodal=true,weights=weights/table3/c.safetensors)"}
  - {label: (d) +LSP sl, spec: "lac_gwcnet(lsp=sl,refine=none,unimodal=true,weights=weights/table3/d.safetensors)"}
  - {label: (e) +LSP full, spec: "lac_gwcnet(lsp=full,refine=none,unimodal=true,weights=weights/table3/e.safetensors)"}
  - {label: (f) +LSP full +DSR, spec: "lac_gwcnet(lsp=full,refine=dsr,n=2,unimodal=true,weights=weights/table3/f.safetensors)"}
  - {label: (g) +LSP full +CSR soft-argmin, spec: "lac_gwcnet(lsp=full,refine=csr,n=2,unimodal=false,weights=weights/table3/g.safetensors)"}
  - {label: (h) LaC (LSP full +CSR +unimodal), spec: "lac_gwcnet(lsp=full,refine=csr,n=2,unimodal=true,weights=weights/table3/h.safetensors)"}
