"""stereo: dense stereo matching from Python, with the C++ toolkit's speed.

    import cv2, stereo
    left, right = cv2.imread("im0.png"), cv2.imread("im1.png")      # or paths
    d = stereo.match(left, right, spec="sgm", max_disp=128)         # float32 H x W, NaN = invalid

    p = stereo.Pipeline("census > sgm(paths=8) > wta > median(k=3)")  # built once, reused
    for scene in stereo.load_dataset("../shared/data"):
        d = p(scene.left, scene.right, max_disp=scene.max_disp)
        print(scene.name, stereo.evaluate(d, scene))                 # the `stereo eval` figures

Images are NumPy arrays (uint8, uint16 or float32; H x W gray or H x W x 3/4 BGR as cv2.imread
gives them) or paths. C-contiguous float32 arrays are used without a copy, and the returned
disparity shares its buffer with the C++ result. Every pipeline run releases the GIL, so threads
can run pipelines side by side (calls on one Pipeline object wait for each other). Errors are raised as
stereo.Error subclasses with the toolkit's messages: IoError (also an OSError), FormatError and
InvalidArgument (also ValueError), ResourceError (also MemoryError).
"""

from ._stereo import (  # noqa: F401
    Error,
    FormatError,
    InvalidArgument,
    IoError,
    ResourceError,
    Scene,
    SceneRef,
    __version__,
    colorize,
    default_preset,
    discover,
    presets,
    read_disparity,
    stages,
    write_disparity,
)
from . import _stereo

__all__ = [
    "match", "Pipeline", "stages", "presets", "read_disparity", "write_disparity", "evaluate",
    "load_dataset", "discover", "colorize", "Scene", "SceneRef", "Error", "IoError", "FormatError",
    "InvalidArgument", "ResourceError", "__version__",
]

#: Range used when neither the call nor the spec gives one (the CLI's default is 64).
DEFAULT_MAX_DISP = 128


class Pipeline:
    """A pipeline built once and run on many pairs; its stages (and any weights they loaded)
    stay alive between calls.

    spec: a preset name (stereo.presets()), a .yaml/.json spec file, or a text spec such as
    "census(w=9,h=7) > sgm(paths=8) > wta"; None or "" is the default preset ("sgm").
    """

    def __init__(self, spec=None):
        self._impl = _stereo.Pipeline(spec or "")

    @property
    def spec(self):
        """Canonical text of the pipeline."""
        return self._impl.spec

    @property
    def name(self):
        """Label: the preset name, the file name or the spec text."""
        return self._impl.name

    @property
    def timings(self):
        """Per-stage wall/CPU ms and peak RSS of the last run (list of dicts)."""
        return self._impl.timings

    @property
    def last_range(self):
        """(min_disp, max_disp) searched by the last run; max is exclusive."""
        return self._impl.last_range

    @property
    def converted_to_gray(self):
        """True when the last run converted a colour input to gray to match a gray one."""
        return self._impl.converted_to_gray

    def __call__(self, left, right=None, max_disp=None, min_disp=None, weights=None, threads=None,
                 max_memory=None):
        """Left-view disparity (float32 H x W, NaN = invalid) of a rectified pair.

        left, right: arrays or paths; or a stereo.Scene as `left` (right omitted), whose images
        and range are used. max_disp is exclusive: the range is [min_disp, max_disp). Unset, it
        is the spec's max_disp, else DEFAULT_MAX_DISP (128); min_disp the spec's, else 0.
        threads: worker threads (None or -1 = all cores); results never depend on it.
        """
        if isinstance(left, Scene):
            if right is not None:
                raise InvalidArgument("pass either a Scene or a left and a right image, not both")
            scene = left
            left, right = scene.left, scene.right
            if max_disp is None:
                max_disp = scene.max_disp
            if min_disp is None:
                min_disp = scene.min_disp
        if right is None:
            raise InvalidArgument("right image: expected an image array or a path, got None")
        if max_disp is None and self._impl.spec_max_disp is None:
            max_disp = DEFAULT_MAX_DISP
        return self._impl.run(left, right, max_disp=max_disp, min_disp=min_disp, weights=weights,
                              threads=threads, max_memory=max_memory)

    match = __call__

    def __repr__(self):
        return "stereo.Pipeline(%r)" % self.spec


def match(left, right, spec="sgm", max_disp=DEFAULT_MAX_DISP, min_disp=0, weights=None, threads=None):
    """One call: the disparity of a rectified pair (float32 H x W, NaN = invalid).

    Equivalent to Pipeline(spec)(left, right, max_disp=max_disp, min_disp=min_disp, ...);
    build a Pipeline for repeated calls. max_disp=None takes the spec's max_disp (else 128).
    """
    return Pipeline(spec)(left, right, max_disp=max_disp, min_disp=min_disp, weights=weights,
                          threads=threads)


def evaluate(estimate, gt, kind="middlebury", nonoccluded=None, max_disp=None, png_scale=0.0):
    """The figures `stereo eval` reports for one estimate, as an ordered dict (percent except the
    errors; NaN where undefined).

    gt: a stereo.Scene (its ground truth, masks and range; exactly the `stereo eval` figures),
    or a ground-truth array / file path (NaN = unknown) scored by the rules of `kind`:
    "middlebury" (2014 rules; also middlebury2001/2003/2005/2006/2014), "kitti" (= kitti2015;
    also kitti2012), "eth3d" or "sceneflow". nonoccluded: optional mask (non-zero = non-occluded),
    which adds the _noc figures. max_disp: Middlebury's clipping bound for estimates (unset: the
    largest GT disparity + 1). png_scale: for 8-bit PNG ground truth files.
    """
    if isinstance(gt, Scene):
        return _stereo.evaluate_scene(estimate, gt)
    return _stereo.evaluate_arrays(estimate, gt, kind, nonoccluded=nonoccluded, max_disp=max_disp,
                                   png_scale=png_scale)


def load_dataset(root, kitti_max_disp=192, eth3d_max_disp=64, sceneflow_max_disp=192):
    """Iterates the scenes under `root` (a scene, a dataset or a tree of datasets in their
    official layouts), sorted by name, loading each one only when it is reached.

    Each item is a stereo.Scene: name, dataset, kind, left, right (float32 canonical images),
    ground_truth (float32, NaN = unknown, or None), nonoccluded (uint8 255 = non-occluded, or
    None), min_disp, max_disp. Raises InvalidArgument when root holds no scene.
    """
    refs = discover(str(root), kitti_max_disp=kitti_max_disp, eth3d_max_disp=eth3d_max_disp,
                    sceneflow_max_disp=sceneflow_max_disp)
    return (ref.load() for ref in refs)
