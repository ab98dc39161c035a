#!/usr/bin/env python3
"""Reference timings and outputs for `cargo bench --bench perception`.

Runs Open3D (single-threaded), fpsample and a NumPy transcription of the CordViP contact
map on the same inputs as the Rust benchmark (../shared/anchors/data plus the clouds the
benchmark writes to OUT_DIR), prints one `time <name> <median_ms>` line per row and writes
the reference outputs (kept indices, labels, FPS indices, contact values) to OUT_DIR as
.npy for the identity comparison.

    python3 perception_reference.py DATA_DIR OUT_DIR
    python3 perception_reference.py --serve DATA_DIR

`--serve` times the whole Open3D pipeline on request, so that the benchmark can take turns
with it and both are measured under the same load: each stdin line `pipeline A|B WARM TIMED`
runs the pipeline WARM times untimed, then TIMED times, and answers `times <ms> ...`;
`quit` (or end of input) ends it.

Needs numpy, open3d (and the libusb-1.0-0 system library), fpsample.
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


def median_ms(fn, reps=REPS):
    fn()
    t = []
    for _ in range(reps):
        t0 = time.perf_counter()
        fn()
        t.append((time.perf_counter() - t0) * 1e3)
    return float(np.median(t))


def row(name, ms):
    print("time %s %.6f" % (name, ms), flush=True)


def open3d():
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


def serve(data):
    o3d = open3d()
    pipelines = {o: pipeline_of(o3d, np.load(os.path.join(data, "obj%s_raw.npy" % o))) for o in "AB"}
    print("ready", flush=True)
    for line in sys.stdin:
        words = line.split()
        if not words or words[0] == "quit":
            break
        if len(words) != 4 or words[0] != "pipeline" or words[1] not in pipelines:
            print("error unknown request: %s" % line.strip(), flush=True)
            continue
        fn, warm, timed = pipelines[words[1]], int(words[2]), int(words[3])
        for _ in range(warm):
            fn()
        t = []
        for _ in range(timed):
            t0 = time.perf_counter()
            fn()
            t.append((time.perf_counter() - t0) * 1e3)
        print("times " + " ".join("%.6f" % x for x in t), flush=True)


def main():
    if sys.argv[1] == "--serve":
        return serve(sys.argv[2])
    data, out = sys.argv[1], sys.argv[2]
    o3d = open3d()
    import fpsample
    ld = lambda n: np.load(os.path.join(data, n + ".npy"))  # noqa: E731
    pc = lambda a: o3d.geometry.PointCloud(o3d.utility.Vector3dVector(a))  # noqa: E731

    for o in "AB":
        raw, ds = ld("obj%s_raw" % o), ld("obj%s_ds8192" % o)
        clean = ld("obj%s_clean" % o)
        # The pipeline alone, before the benchmark's own runs (the ratio uses the runs
        # taken in turns with the benchmark's, in `--serve` mode).
        row("open3d.pipeline_alone_%s" % o, median_ms(pipeline_of(o3d, raw)))

        # Stages on the same inputs as the Rust rows.
        cds = pc(ds)
        row("open3d.sor_%s" % o, median_ms(lambda: cds.remove_statistical_outlier(P["sor_k"], P["sor_ratio"])))
        sor_c, sor_i = cds.remove_statistical_outlier(P["sor_k"], P["sor_ratio"])
        row("open3d.ror_%s" % o, median_ms(lambda: sor_c.remove_radius_outlier(P["ror_n"], P["ror_r"])))
        _, ror_i = sor_c.remove_radius_outlier(P["ror_n"], P["ror_r"])
        dbin = pc(ld("obj%s_dbscan_in" % o))
        row("open3d.dbscan_%s" % o, median_ms(lambda: dbin.cluster_dbscan(P["db_eps"], P["db_min"])))
        cclean = pc(clean)
        row("open3d.fps_%s" % o, median_ms(lambda: cclean.farthest_point_down_sample(P["fps_n"], 0)))
        np.save(os.path.join(out, "ref_obj%s_sor_kept.npy" % o), np.asarray(sor_i, np.int64))
        np.save(os.path.join(out, "ref_obj%s_ror_kept.npy" % o), np.asarray(ror_i, np.int64))
        # A harder DBSCAN input: the downsampled cloud with its outliers and blobs.
        lab = np.asarray(cds.cluster_dbscan(P["db_eps"], P["db_min"]), np.int32)
        np.save(os.path.join(out, "ref_obj%s_ds_dbscan_labels.npy" % o), lab)
        # FPS 8192 -> 512 on the downsampled cloud; fpsample's variants on the same input.
        ds32 = np.ascontiguousarray(ds.astype(np.float32))
        fps_rows = {
            "fps": lambda: fpsample.fps_sampling(ds32, P["fps_n"], start_idx=0),
            "fps_npdu": lambda: fpsample.fps_npdu_sampling(ds32, P["fps_n"], start_idx=0),
            "bucket_kdtree": lambda: fpsample.bucket_fps_kdtree_sampling(ds32, P["fps_n"], start_idx=0),
            "bucket_kdline_h5": lambda: fpsample.bucket_fps_kdline_sampling(ds32, P["fps_n"], h=5, start_idx=0),
            "bucket_kdline_h7": lambda: fpsample.bucket_fps_kdline_sampling(ds32, P["fps_n"], h=7, start_idx=0),
        }
        for name, fn in fps_rows.items():
            row("fpsample.%s_%s" % (name, o), median_ms(fn))
        got = np.asarray(cds.farthest_point_down_sample(P["fps_n"], 0).points)
        idx = np.flatnonzero((ds[:, None, :] == got[None, :, :]).all(2).any(1))
        np.save(os.path.join(out, "ref_obj%s_ds_fps_indices.npy" % o), idx.astype(np.int64))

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
        row("numpy.contact_map", median_ms(contact))
        np.save(os.path.join(out, "ref_contact.npy"), contact())


if __name__ == "__main__":
    main()
