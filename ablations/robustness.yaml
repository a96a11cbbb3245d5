# Robustness of the matching costs to radiometric changes of the right image (the LaC claim that
# LSP is robust to illumination and colour change), every cost in the same SGM chain:
#   stereo ablate ablations/robustness.yaml --threads 2
# Colour scenes only (Middlebury 2001-2006, KITTI 2015), so the colour shift means something.
# A learned cost is not in this table yet (see the README).
name: robustness
datasets:
  - ../../shared/data/middlebury2001
  - ../../shared/data/middlebury2003
  - ../../shared/data/middlebury2005
  - ../../shared/data/middlebury2006
  - ../../shared/data/kitti2015
variants:
  - {label: AD, spec: "ad(trunc=20) > sgm(paths=8,p1=4,p2=40) > wta(subpixel=parabola,right=true) > lr_check(max_diff=2) > fill > median(k=5)"}
  - {label: Census, spec: sgm}
  - {label: LSP, spec: lsp}
  - {label: LSP-hamming, spec: "lsp(metric=hamming) > sgm(paths=8,p1=4,p2=40) > wta(subpixel=parabola,right=true) > lr_check(max_diff=2) > fill > median(k=5)"}
  - {label: LSP+Census, spec: lsp_census}
perturbations: [none, "illum(0.5)", "illum(1.5)", "color(30,0,-30)", "gain(0.7)", "gamma(1.8)", "noise(6)", "haze(0.4)"]
