# tests/validate/hdr.py - behind tests/validate/hdr.sh: OpenCV's Robertson
# calibration of the same 8-bit brackets (the independent reference), and
# the figures comparing mb's curves, OpenCV's and the true ones.
#
#   python3 hdr.py GAMMAS LIST name=resp.txt ...
#
# GAMMAS "r,g,b" of the true response z = X^(1/gamma); LIST lines
# "file time" of one bracket; each name=file an mbhdr(5) response file
# (8 bits, 256 levels, one curve or three) whose figures are printed with
# the suffix _name.  Prints "name value" lines:
#   hdr_curve_rel_err_C_NAME  max over codes 20..235 of |X/X_true - 1|,
#                             both curves taken relative to their value at
#                             code 128 (brackets fix a curve only up to a
#                             factor; mb pins its curves there)
#   hdr_spread_C_NAME         mean over pixels of the standard deviation of
#                             ln(X(z_j) / t_j) over the exposures j with
#                             codes 20..235 (pixels with two or more)
# for C in r, g, b and NAME opencv too.
import sys

import cv2
import numpy as np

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


def figures(name, lnx, gammas, imgs, times):
    codes = np.arange(256)
    win = (codes >= LO) & (codes <= HI)
    for c, cn in enumerate('rgb'):
        true = gammas[c] * np.log(np.maximum(codes, 0.25) / 255.0)
        d = (lnx[:, c] - lnx[MID, c]) - (true - true[MID])
        err = np.abs(np.exp(d[win]) - 1).max()
        print('hdr_curve_rel_err_%s_%s %.5f' % (cn, name, err))
    for c, cn in enumerate('rgb'):
        z = imgs[:, :, :, c]                      # exposures x H x W
        est = lnx[z, c] - np.log(times)[:, None, None]
        ok = (z >= LO) & (z <= HI)
        n = ok.sum(axis=0)
        m = np.where(ok, est, 0).sum(axis=0) / np.maximum(n, 1)
        v = np.where(ok, (est - m) ** 2, 0).sum(axis=0) / np.maximum(n - 1, 1)
        sel = n >= 2
        print('hdr_spread_%s_%s %.5f' % (cn, name, np.sqrt(v[sel]).mean()))


def main():
    gammas = [float(v) for v in sys.argv[1].split(',')]
    files, times = [], []
    with open(sys.argv[2]) as f:
        for line in f:
            p, t = line.split()
            files.append(p)
            times.append(float(t))
    # OpenCV reads BGR; mb's channels are R, G, B
    bgr = [cv2.imread(p, cv2.IMREAD_UNCHANGED) for p in files]
    if any(im is None or im.dtype != np.uint8 for im in bgr):
        raise SystemExit('hdr.py: brackets must be 8-bit')
    times = np.array(times, dtype=np.float32)
    robertson = cv2.createCalibrateRobertson()
    resp = robertson.process(bgr, times)      # 256 x 1 x 3, BGR, linear
    lnx_cv = np.log(np.maximum(resp[:, 0, ::-1].astype(np.float64), 1e-30))
    rgb = np.stack([im[:, :, ::-1] for im in bgr]).astype(np.intp)
    figures('opencv', lnx_cv, gammas, rgb, times.astype(np.float64))
    for arg in sys.argv[3:]:
        name, path = arg.split('=', 1)
        figures(name, load_mb(path), gammas, rgb, times.astype(np.float64))


main()
