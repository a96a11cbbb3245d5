# Classical costs (ad, census, lsp, lsp+census) x aggregations (box, sgm) on the developer set
# (../shared/data next to the checkout): 8 variants x 36 scenes.
#   stereo ablate ablations/classical.yaml --threads 2
# Every pipeline ends in the same refinement chain as the sgm preset, so the rows differ only in
# the cost and the aggregation.
name: classical
datasets: [../../shared/data]
variants:
  - {label: ad + box, spec: "ad > box(r=3) > wta(subpixel=parabola,right=true) > lr_check(max_diff=2) > fill > median(k=5)"}
  - {label: census + box, spec: "census > box(r=3) > wta(subpixel=parabola,right=true) > lr_check(max_diff=2) > fill > median(k=5)"}
  - {label: lsp + box, spec: "lsp > box(r=3) > wta(subpixel=parabola,right=true) > lr_check(max_diff=2) > fill > median(k=5)"}
  - {label: ad + sgm, spec: "ad(trunc=20) > sgm(paths=8,p1=4,p2=40) > wta(subpixel=parabola,right=true) > lr_check(max_diff=2) > fill > median(k=5)"}
  - {label: census + sgm, spec: sgm}
  - {label: lsp + sgm, spec: lsp}
  - {label: lsp+census + box, spec: "lsp_census > box(r=3) > wta(subpixel=parabola,right=true) > lr_check(max_diff=2) > fill > median(k=5)"}
  - {label: lsp+census + sgm, spec: lsp_census}
