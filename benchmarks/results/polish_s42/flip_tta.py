import sys, numpy as np
from gatevision.tinyyolo.data import YoloDataset
from gatevision.tinyyolo.runtime import GateDetector
from gatevision.tinyyolo.metrics import detection_metrics

def grid_boxes(g):  # g (N,S,S,5) -> (N,S*S,5) image coords
    n, s = g.shape[:2]
    rows, cols = np.meshgrid(np.arange(s), np.arange(s), indexing="ij")
    x = (cols[None] + g[..., 1]) / s; y = (rows[None] + g[..., 2]) / s
    return np.stack([g[..., 0], x, y, g[..., 3], g[..., 4]], -1).reshape(n, s * s, 5)

def iou(a, b):  # a (K,4) xywh, b (4,)
    ax0, ay0, ax1, ay1 = a[:, 0]-a[:, 2]/2, a[:, 1]-a[:, 3]/2, a[:, 0]+a[:, 2]/2, a[:, 1]+a[:, 3]/2
    bx0, by0, bx1, by1 = b[0]-b[2]/2, b[1]-b[3]/2, b[0]+b[2]/2, b[1]+b[3]/2
    iw = np.clip(np.minimum(ax1, bx1)-np.maximum(ax0, bx0), 0, None); ih = np.clip(np.minimum(ay1, by1)-np.maximum(ay0, by0), 0, None)
    inter = iw*ih; return inter/(a[:, 2]*a[:, 3]+b[2]*b[3]-inter+1e-12)

def fuse(gb, frac, min_iou):
    out = []
    for boxes in gb:
        top = boxes[np.argmax(boxes[:, 0])]
        keep = (boxes[:, 0] >= frac*top[0]) & (iou(boxes[:, 1:], top[1:]) >= min_iou)
        w = boxes[keep, 0]
        # fuse corners
        c = boxes[keep, 1:]
        x0 = c[:, 0]-c[:, 2]/2; x1 = c[:, 0]+c[:, 2]/2; y0 = c[:, 1]-c[:, 3]/2; y1 = c[:, 1]+c[:, 3]/2
        X0, X1, Y0, Y1 = [(v*w).sum()/w.sum() for v in (x0, x1, y0, y1)]
        out.append([top[0], (X0+X1)/2, (Y0+Y1)/2, X1-X0, Y1-Y0])
    return np.array(out)

det = GateDetector(sys.argv[1])
for data in sys.argv[2:]:
    ds = YoloDataset.load(data, "test")
    P, G, PF = [], [], []
    for s in range(0, len(ds), 32):
        ims = [ds.read(i) for i in range(s, min(s+32, len(ds)))]
        o = det(ims, outputs=("bbox", "grid"))
        P.append(o["bbox"]); G.append(o["grid"])
        of = det([im[:, ::-1].copy() for im in ims], outputs=("bbox",))["bbox"].copy()
        of[:, 1] = 1 - of[:, 1]; PF.append(of)
    P, G, PF = map(np.concatenate, (P, G, PF))
    gb = grid_boxes(G)
    print(data, "argmax", round(detection_metrics(P, ds.boxes, det.threshold)["mean_iou"], 4))
    for frac in (0.3, 0.5, 0.7):
        for mi in (0.3, 0.5):
            m = detection_metrics(fuse(gb, frac, mi), ds.boxes, det.threshold)
            print(f"  fuse frac={frac} iou>={mi}: mIoU {m['mean_iou']:.4f} rec {m['recall_50']:.3f} AP {m['ap_50']:.3f}")
    # flip TTA: corner average, conf = mean
    def corners(b): return np.stack([b[:, 1]-b[:, 3]/2, b[:, 2]-b[:, 4]/2, b[:, 1]+b[:, 3]/2, b[:, 2]+b[:, 4]/2], 1)
    c = (corners(P)+corners(PF))/2
    T = np.stack([(P[:, 0]+PF[:, 0])/2, (c[:, 0]+c[:, 2])/2, (c[:, 1]+c[:, 3])/2, c[:, 2]-c[:, 0], c[:, 3]-c[:, 1]], 1)
    m = detection_metrics(T, ds.boxes, det.threshold); m2 = detection_metrics(P, ds.boxes, det.threshold)
    print(f"  flipTTA: mIoU {m['mean_iou']:.4f} rec {m['recall_50']:.3f} AP {m['ap_50']:.3f} fp {m['fpr_negatives']:.3f} | base rec {m2['recall_50']:.3f} AP {m2['ap_50']:.3f} fp {m2['fpr_negatives']:.3f}")
    mf = detection_metrics(PF, ds.boxes, det.threshold); print(f"  flipped only: mIoU {mf['mean_iou']:.4f}")
