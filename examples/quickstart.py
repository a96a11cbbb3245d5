import stereo

left, right = "datasets/sample/tsukuba/imL.png", "datasets/sample/tsukuba/imR.png"  # or cv2.imread arrays
d = stereo.match(left, right, spec="sgm", max_disp=16)  # float32 H x W, NaN = invalid
print(d.shape, d.dtype, "%.1f%% valid" % (100.0 * (d == d).mean()))

pipeline = stereo.Pipeline("census > sgm(paths=8) > wta(subpixel=parabola) > median(k=3)")  # built once
for scene in stereo.load_dataset("datasets/sample"):  # every scene under a folder, official layouts
    figures = stereo.evaluate(pipeline(scene), scene)  # the figures `stereo eval` prints
    print(scene.name, {name: round(value, 2) for name, value in figures.items()})
