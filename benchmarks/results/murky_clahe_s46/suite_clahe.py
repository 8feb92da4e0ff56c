"""Suite cells with CLAHE (L channel of LAB; clip and tile count from argv) in front of the detector, by
replacing GateDetector.preprocess. Usage: suite_clahe.py CONTROLLERS OUT CLIP TILES CONDITIONS. The cells' key
cannot tell the enhancement apart (same detector file), so give it a folder of its own (session 46)."""
import sys, numpy as np, cv2
from gatevision.tinyyolo import runtime
from gatevision.tinyyolo.data import preprocess
CLIP, TILES = float(sys.argv[3]), int(sys.argv[4])
def clahe(img):
    lab = cv2.cvtColor(np.ascontiguousarray(img), cv2.COLOR_RGB2LAB)
    lab[..., 0] = cv2.createCLAHE(clipLimit=CLIP, tileGridSize=(TILES, TILES)).apply(lab[..., 0])
    return cv2.cvtColor(lab, cv2.COLOR_LAB2RGB)
def pre(self, images):
    arr = np.asarray(images)
    if arr.ndim == 3: arr = arr[None]
    return preprocess(np.stack([clahe(a) for a in arr]), self.input_size)
runtime.GateDetector.preprocess = pre
if __name__ == '__main__':
    from gatevision.nav.evalrun import suite_controllers
    from gatevision.nav.robust import run_suite
    ctrl = suite_controllers(sys.argv[1].split(","), "weights/detector_mixed.onnx", None)
    print(run_suite(ctrl, sys.argv[2], conditions=sys.argv[5].split(","), episodes=30, progress=False)["table"])
