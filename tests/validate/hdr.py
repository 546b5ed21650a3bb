# tests/validate/hdr.py - behind tests/validate/hdr.sh: OpenCV's Robertson
# calibration and merge of the same 8-bit brackets (the independent
# reference), and the figures comparing mb's curves, OpenCV's and the true
# ones.
#
#   python3 hdr.py GAMMAS LIST HELD TRUTH name=resp.txt ... merge:name=img.tif ...
#
# GAMMAS "r,g,b" of the true response z = X^(1/gamma); LIST lines "file
# time" of the bracket the curves were recovered from; HELD the same for a
# second bracket of the same camera the curves never saw (another view,
# lamp and exposure times); TRUTH the irradiance of HELD's photo at 1 s
# (mb-synth photos -X).  Each name=file an mbhdr(5) response file (8 bits,
# 256 levels, one curve or three) whose figures are printed with the suffix
# _name; each merge:name=file a merge of HELD (a float TIFF or EXR).
# Prints "name value" lines, C for r, g, b:
#   hdr_curve_rel_err_C_NAME  max over codes 20..235 of |X/X_true - 1|,
#                             both curves taken relative to their value at
#                             code 128 (brackets fix a curve only up to a
#                             factor; mb pins its curves there)
#   hdr_spread_C_NAME         on HELD: mean over pixels of the standard
#                             deviation of ln(X(z_j) / t_j) over the
#                             exposures j with codes 20..235 (pixels with
#                             two or more)
#   hdr_spread_insample_C_NAME  the same on LIST, the curves' own data
#   hdr_merge_rms_C_NAME      the RMS over pixels of ln(E / E_true) of a
#                             merge of HELD, less its median (the unit of
#                             E is the curve's), over the pixels with some
#                             exposure at codes 20..235
# for NAME opencv too (OpenCV's MergeRobertson through its own curve), and
# opencv_true (its MergeRobertson through the true curve).
import os
import sys

os.environ.setdefault('OPENCV_IO_ENABLE_OPENEXR', '1')  # before cv2 loads
import cv2  # noqa: E402
import numpy as np  # noqa: E402

LO, HI, MID = 20, 235, 128


def load_mb(path):
    """ln X per code and channel (256 x 3) from a response file"""
    chans, rows = None, []
    with open(path) as f:
        for line in f:
            line = line.strip()
            if not line or line.startswith('#'):
                continue
            if line.startswith('CHANNELS='):
                chans = line[9:].split()
            elif '=' in line:
                if line.startswith('BITS=') and line != 'BITS=8':
                    raise SystemExit('hdr.py: %s: 8 bits only' % path)
            else:
                rows.append([float(v) for v in line.split()[1:]])
    g = np.array(rows)
    if g.shape[0] != 256:
        raise SystemExit('hdr.py: %s: not 256 levels' % path)
    if g.shape[1] == 1:
        g = np.repeat(g, 3, axis=1)
    elif chans != ['R', 'G', 'B']:
        raise SystemExit('hdr.py: %s: channels %s, not R G B' % (path, chans))
    return g


def load_list(path):
    """the bracket of a list: BGR images as OpenCV reads them, R G B codes
    (exposures x H x W x 3), times"""
    d = os.path.dirname(path)
    files, times = [], []
    with open(path) as f:
        for line in f:
            p, t = line.split()
            files.append(os.path.join(d, p))
            times.append(float(t))
    bgr = [cv2.imread(p, cv2.IMREAD_UNCHANGED) for p in files]
    if any(im is None or im.dtype != np.uint8 for im in bgr):
        raise SystemExit('hdr.py: %s: brackets must be 8-bit' % path)
    rgb = np.stack([im[:, :, ::-1] for im in bgr]).astype(np.intp)
    return bgr, rgb, np.array(times)


def load_float(path):
    im = cv2.imread(path, cv2.IMREAD_UNCHANGED)
    if im is None or im.ndim != 3:
        raise SystemExit('hdr.py: %s: not a colour float image' % path)
    return im[:, :, ::-1].astype(np.float64)


def curve_err(name, lnx, gammas):
    codes = np.arange(256)
    win = (codes >= LO) & (codes <= HI)
    for c, cn in enumerate('rgb'):
        true = gammas[c] * np.log(np.maximum(codes, 0.25) / 255.0)
        d = (lnx[:, c] - lnx[MID, c]) - (true - true[MID])
        err = np.abs(np.exp(d[win]) - 1).max()
        print('hdr_curve_rel_err_%s_%s %.5f' % (cn, name, err))


def spread(figure, name, lnx, imgs, times):
    for c, cn in enumerate('rgb'):
        z = imgs[:, :, :, c]                      # exposures x H x W
        est = lnx[z, c] - np.log(times)[:, None, None]
        ok = (z >= LO) & (z <= HI)
        n = ok.sum(axis=0)
        m = np.where(ok, est, 0).sum(axis=0) / np.maximum(n, 1)
        v = np.where(ok, (est - m) ** 2, 0).sum(axis=0) / np.maximum(n - 1, 1)
        sel = n >= 2
        print('%s_%s_%s %.5f' % (figure, cn, name, np.sqrt(v[sel]).mean()))


def merge_rms(name, e, truth, imgs):
    seen = ((imgs >= LO) & (imgs <= HI)).any(axis=0)
    for c, cn in enumerate('rgb'):
        sel = seen[:, :, c] & (truth[:, :, c] > 0) & (e[:, :, c] > 0)
        d = np.log(e[:, :, c][sel] / truth[:, :, c][sel])
        d -= np.median(d)
        print('hdr_merge_rms_%s_%s %.5f' % (cn, name, np.sqrt((d ** 2).mean())))


def main():
    gammas = [float(v) for v in sys.argv[1].split(',')]
    bgr, rgb, times = load_list(sys.argv[2])
    hbgr, hrgb, htimes = load_list(sys.argv[3])
    truth = load_float(sys.argv[4])
    robertson = cv2.createCalibrateRobertson()
    resp = robertson.process(bgr, times.astype(np.float32))  # 256 x 1 x 3, BGR
    curves = [('opencv', np.log(np.maximum(resp[:, 0, ::-1].astype(np.float64), 1e-30)))]
    # the true curve, BGR, X = (z / 255)^gamma, as OpenCV takes a response
    lnz = np.log(np.maximum(np.arange(256), 0.25) / 255.0)
    true_resp = np.exp(np.outer(lnz, gammas[::-1])).astype(np.float32)[:, None, :]
    mr = cv2.createMergeRobertson()
    ht = htimes.astype(np.float32)
    merges = [('opencv', mr.process(hbgr, ht, resp)[:, :, ::-1].astype(np.float64)),
              ('opencv_true', mr.process(hbgr, ht, true_resp)[:, :, ::-1].astype(np.float64))]
    for arg in sys.argv[5:]:
        name, path = arg.split('=', 1)
        if name.startswith('merge:'):
            merges.append((name[6:], load_float(path)))
        else:
            curves.append((name, load_mb(path)))
    for name, lnx in curves:
        curve_err(name, lnx, gammas)
        spread('hdr_spread', name, lnx, hrgb, htimes)
        spread('hdr_spread_insample', name, lnx, rgb, times)
    for name, e in merges:
        merge_rms(name, e, truth, hrgb)


main()
