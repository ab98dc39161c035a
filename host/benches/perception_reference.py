#!/usr/bin/env python3
"""Reference timings and outputs for `cargo bench --bench perception`.

Runs Open3D (single-threaded), fpsample and a NumPy transcription of the CordViP contact
map on the same inputs as the Rust benchmark (../shared/anchors/data plus the clouds the
benchmark writes to OUT_DIR), prints one `time <name> <median_ms>` line per row and writes
the reference outputs (kept indices, labels, FPS indices, contact values) to OUT_DIR as
.npy for the identity comparison.

    python3 perception_reference.py DATA_DIR OUT_DIR
    python3 perception_reference.py --serve DATA_DIR OUT_DIR

`--serve` times the same rows on request, so that the benchmark can take turns with them
and both sides are measured under the same load: each stdin line `time NAME WARM TIMED`
(NAME one of the printed row names) runs the row WARM times untimed, then TIMED times,
and answers `times <ms> ...` (or `error ...`); `quit`, an empty line or the end of input
ends it.

Needs numpy, open3d, fpsample, and libusb-1.0 for Open3D's wheel: the system's
libusb-1.0-0, else the copy in the pinned libusb-package wheel.
"""
import os
import sys
import time

for var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ[var] = "1"

import numpy as np  # noqa: E402

REPS = 15
P = dict(crop_min=(0.25, -0.25, -0.02), crop_max=(0.75, 0.25, 0.35), max_points=8192,
         sor_k=20, sor_ratio=2.0, ror_n=16, ror_r=0.01, db_eps=0.01, db_min=10, fps_n=512)


def times_ms(fn, warm, timed):
    """The wall times (ms) of `timed` runs of `fn` after `warm` untimed ones."""
    for _ in range(warm):
        fn()
    t = []
    for _ in range(timed):
        t0 = time.perf_counter()
        fn()
        t.append((time.perf_counter() - t0) * 1e3)
    return t


def median_ms(fn, reps=REPS):
    return float(np.median(times_ms(fn, 1, reps)))


def row(name, ms):
    print("time %s %.6f" % (name, ms), flush=True)


def preload_libusb():
    """Open3D's wheel links libusb-1.0.so.0, which a fresh Debian does not have. Where the
    system lacks it, the copy in the libusb-package wheel (requirements.txt) is loaded
    first: the dynamic linker then finds that soname already loaded."""
    import ctypes
    import importlib.util
    try:
        ctypes.CDLL("libusb-1.0.so.0", mode=ctypes.RTLD_GLOBAL)
        return
    except OSError:
        pass
    spec = importlib.util.find_spec("libusb_package")
    for d in (spec.submodule_search_locations or []) if spec else []:
        path = os.path.join(d, "libusb-1.0.so")
        if os.path.isfile(path):
            ctypes.CDLL(path, mode=ctypes.RTLD_GLOBAL)
            return


def open3d():
    preload_libusb()
    import open3d as o3d
    o3d.utility.set_verbosity_level(o3d.utility.VerbosityLevel.Error)
    o3d.utility.set_max_threads(1)
    return o3d


def pipeline_of(o3d, raw):
    """The whole per-object pipeline on a masked cloud, as the Rust `DenoisePipeline` runs it."""
    aabb = o3d.geometry.AxisAlignedBoundingBox(np.array(P["crop_min"]), np.array(P["crop_max"]))

    def pipeline():
        o3d.utility.random.seed(0)
        c = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(raw)).crop(aabb)
        n = len(c.points)
        if n > P["max_points"]:
            c = c.random_down_sample(min(1.0, (P["max_points"] + 0.5) / n))
        c, _ = c.remove_statistical_outlier(P["sor_k"], P["sor_ratio"])
        c, _ = c.remove_radius_outlier(P["ror_n"], P["ror_r"])
        lab = np.asarray(c.cluster_dbscan(P["db_eps"], P["db_min"]))
        cnt = np.bincount(lab[lab >= 0])
        c = c.select_by_index(np.flatnonzero(lab == cnt.argmax()).tolist())
        return np.asarray(c.farthest_point_down_sample(P["fps_n"], 0).points)
    return pipeline


def timed_rows(o3d, data, out):
    """Every timed reference row, by the name the benchmark reads: name -> function."""
    import fpsample
    ld = lambda n: np.load(os.path.join(data, n + ".npy"))  # noqa: E731
    pc = lambda a: o3d.geometry.PointCloud(o3d.utility.Vector3dVector(a))  # noqa: E731
    rows = {}
    for o in "AB":
        rows["open3d.pipeline_%s" % o] = pipeline_of(o3d, ld("obj%s_raw" % o))
        # Stages on the same inputs as the Rust rows.
        cds = pc(ld("obj%s_ds8192" % o))
        rows["open3d.sor_%s" % o] = lambda c=cds: c.remove_statistical_outlier(P["sor_k"], P["sor_ratio"])
        sor_c, _ = cds.remove_statistical_outlier(P["sor_k"], P["sor_ratio"])
        rows["open3d.ror_%s" % o] = lambda c=sor_c: c.remove_radius_outlier(P["ror_n"], P["ror_r"])
        dbin = pc(ld("obj%s_dbscan_in" % o))
        rows["open3d.dbscan_%s" % o] = lambda c=dbin: c.cluster_dbscan(P["db_eps"], P["db_min"])
        cclean = pc(ld("obj%s_clean" % o))
        rows["open3d.fps_%s" % o] = lambda c=cclean: c.farthest_point_down_sample(P["fps_n"], 0)
        # FPS 8192 -> 512 with fpsample's variants, on the downsampled cloud.
        ds32 = np.ascontiguousarray(ld("obj%s_ds8192" % o).astype(np.float32))
        n = P["fps_n"]
        variants = {
            "fps": lambda d=ds32: fpsample.fps_sampling(d, n, start_idx=0),
            "fps_npdu": lambda d=ds32: fpsample.fps_npdu_sampling(d, n, start_idx=0),
            "bucket_kdtree": lambda d=ds32: fpsample.bucket_fps_kdtree_sampling(d, n, start_idx=0),
            "bucket_kdline_h5": lambda d=ds32: fpsample.bucket_fps_kdline_sampling(d, n, h=5, start_idx=0),
            "bucket_kdline_h7": lambda d=ds32: fpsample.bucket_fps_kdline_sampling(d, n, h=7, start_idx=0),
        }
        for name, fn in variants.items():
            rows["fpsample.%s_%s" % (name, o)] = fn
    # Contact map: Open3D normals (KNN 30) and a NumPy transcription of CordViP's formula.
    obj_f, hand_f = os.path.join(out, "contact_object.npy"), os.path.join(out, "contact_hand.npy")
    if os.path.exists(obj_f):
        obj, hand = np.load(obj_f), np.load(hand_f)
        c = pc(obj)

        def contact():
            c.estimate_normals(o3d.geometry.KDTreeSearchParamKNN(30))
            n = np.asarray(c.normals)
            d = hand[None, :, :] - obj[:, None, :]
            dist = np.linalg.norm(d, axis=2)
            cos = np.abs((d * n[:, None, :]).sum(2)) / np.maximum(dist, 1e-300)
            D = (np.exp(1.0 * (1.0 - cos)) * dist).min(1)
            return 1.0 - np.tanh(10.0 * D / 2.0)
        rows["numpy.contact_map"] = contact
    return rows


def serve(data, out):
    rows = timed_rows(open3d(), data, out)
    print("ready", flush=True)
    for line in sys.stdin:
        words = line.split()
        if not words or words[0] == "quit":
            break
        counts = [w for w in words[2:] if w.isdigit()]
        if len(words) != 4 or words[0] != "time" or words[1] not in rows or len(counts) != 2:
            print("error unknown request: %s" % line.strip(), flush=True)
            continue
        t = times_ms(rows[words[1]], int(counts[0]), int(counts[1]))
        print("times " + " ".join("%.6f" % x for x in t), flush=True)


def main():
    if sys.argv[1] == "--serve":
        return serve(sys.argv[2], sys.argv[3])
    data, out = sys.argv[1], sys.argv[2]
    o3d = open3d()
    # Each row alone, one after the other (the benchmark also times them in turns with
    # its own runs, through `--serve`).
    rows = timed_rows(o3d, data, out)
    for name, fn in rows.items():
        row(name, median_ms(fn))

    # The reference outputs, for the identity comparison.
    ld = lambda n: np.load(os.path.join(data, n + ".npy"))  # noqa: E731
    pc = lambda a: o3d.geometry.PointCloud(o3d.utility.Vector3dVector(a))  # noqa: E731
    for o in "AB":
        ds = ld("obj%s_ds8192" % o)
        cds = pc(ds)
        sor_c, sor_i = cds.remove_statistical_outlier(P["sor_k"], P["sor_ratio"])
        _, ror_i = sor_c.remove_radius_outlier(P["ror_n"], P["ror_r"])
        np.save(os.path.join(out, "ref_obj%s_sor_kept.npy" % o), np.asarray(sor_i, np.int64))
        np.save(os.path.join(out, "ref_obj%s_ror_kept.npy" % o), np.asarray(ror_i, np.int64))
        # A harder DBSCAN input: the downsampled cloud with its outliers and blobs.
        lab = np.asarray(cds.cluster_dbscan(P["db_eps"], P["db_min"]), np.int32)
        np.save(os.path.join(out, "ref_obj%s_ds_dbscan_labels.npy" % o), lab)
        got = np.asarray(cds.farthest_point_down_sample(P["fps_n"], 0).points)
        idx = np.flatnonzero((ds[:, None, :] == got[None, :, :]).all(2).any(1))
        np.save(os.path.join(out, "ref_obj%s_ds_fps_indices.npy" % o), idx.astype(np.int64))
    if "numpy.contact_map" in rows:
        np.save(os.path.join(out, "ref_contact.npy"), rows["numpy.contact_map"]())


if __name__ == "__main__":
    main()
