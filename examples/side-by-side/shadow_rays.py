#!/usr/bin/env python3
"""Shadow rays of one floor36 scene through Intel Embree (embreex) and Mitsuba 3, beside ours.

Not part of the Rust build: run it in a venv outside the repo (docs/BENCHMARKS.md, "Shadow rays
side by side"):

    python3 -m venv /tmp/venv-ext && /tmp/venv-ext/bin/pip install numpy embreex mitsuba
    cargo run --release -- scene --id 100 --export /tmp/s100.toml --terms /tmp/s100-terms.csv
    /tmp/venv-ext/bin/python examples/side-by-side/shadow_rays.py /tmp/s100.toml /tmp/s100-terms.csv

Every (receiver, emitter) segment of the scene, trimmed to [1e-4, 1 - 1e-4] as the oracle
trims it, is asked "is anything in the way?". Embree sees triangulated spheres (an icosphere
circumscribing each sphere, so a ray it calls clear is clear of the true sphere too); Mitsuba
sees analytic spheres. Prints rays per second (median of repeats) and the disagreements with
our oracle, split by whether |clearance| is above the tessellation's worst gap (where the two
must agree) or inside it.
"""
import sys, time, tomllib
import numpy as np


def icosphere(level):
    t = (1 + 5 ** 0.5) / 2
    v = [(-1, t, 0), (1, t, 0), (-1, -t, 0), (1, -t, 0), (0, -1, t), (0, 1, t),
         (0, -1, -t), (0, 1, -t), (t, 0, -1), (t, 0, 1), (-t, 0, -1), (-t, 0, 1)]
    f = [(0, 11, 5), (0, 5, 1), (0, 1, 7), (0, 7, 10), (0, 10, 11), (1, 5, 9), (5, 11, 4),
         (11, 10, 2), (10, 7, 6), (7, 1, 8), (3, 9, 4), (3, 4, 2), (3, 2, 6), (3, 6, 8),
         (3, 8, 9), (4, 9, 5), (2, 4, 11), (6, 2, 10), (8, 6, 7), (9, 8, 1)]
    v = [np.array(x, float) / np.linalg.norm(x) for x in v]
    for _ in range(level):
        mid, nf = {}, []
        def m(a, b):
            k = (min(a, b), max(a, b))
            if k not in mid:
                x = v[a] + v[b]
                v.append(x / np.linalg.norm(x))
                mid[k] = len(v) - 1
            return mid[k]
        for a, b, c in f:
            ab, bc, ca = m(a, b), m(b, c), m(c, a)
            nf += [(a, ab, ca), (b, bc, ab), (c, ca, bc), (ab, bc, ca)]
        f = nf
    v, f = np.array(v), np.array(f)
    # Inradius of the unit icosphere: the smallest distance from the centre to a face plane.
    a, b, c = v[f[:, 0]], v[f[:, 1]], v[f[:, 2]]
    n = np.cross(b - a, c - a)
    inr = np.min(np.abs(np.einsum("ij,ij->i", n / np.linalg.norm(n, axis=1)[:, None], a)))
    return v, f, inr


def median_rate(fn, rays, repeats=15):
    times = []
    for _ in range(repeats):
        t = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t)
    return out, rays / np.median(times), np.median(times)


def main():
    scene = tomllib.load(open(sys.argv[1], "rb"))
    terms = np.loadtxt(sys.argv[2], delimiter=",", skiprows=1)
    p, l, d_ours, v_ours = terms[:, 2:5], terms[:, 5:8], terms[:, 8], terms[:, 9].astype(bool)
    spheres = [(np.array(s["center"], float), float(s["radius"])) for s in scene["spheres"]]
    trim = 1e-4
    o = p + trim * (l - p)
    dirs = (1 - 2 * trim) * (l - p)
    print(f"{len(p)} segments, {len(spheres)} spheres; ours: {v_ours.mean():.4f} visible")

    try:
        from embreex import rtcore_scene as rtcs
        from embreex.mesh_construction import TriangleMesh
        uv, uf, inr = icosphere(4)
        verts, faces = [], []
        for c, r in spheres:
            faces.append(uf + len(verts) * len(uv))
            verts.append(c + uv * (r / inr))  # circumscribing: every face plane at distance >= r
        verts, faces = np.concatenate(verts), np.concatenate(faces)
        es = rtcs.EmbreeScene()
        TriangleMesh(es, verts.astype(np.float32), faces.astype(np.int32))
        of, df = o.astype(np.float32), dirs.astype(np.float32)
        dists = np.ones(len(p), np.float32)
        hit, rate, t = median_rate(lambda: es.run(of, df, dists=dists, query="OCCLUDED"), len(p))
        v_emb = np.asarray(hit) < 0  # embreex: -1 where unoccluded
        # The circumscribed mesh reaches at most r (1/inr - 1) beyond the sphere, plus float32
        # rounding of the endpoints: outside that band the answers must agree.
        band = max(r for _, r in spheres) * (1 / inr - 1) + 1e-5
        far = np.abs(d_ours) > band
        print(f"embree (embreex {len(faces)} triangles, float32, single-ray API): "
              f"{rate / 1e6:.2f} M rays/s ({t * 1e3:.2f} ms); "
              f"disagreements {int(np.sum(v_emb != v_ours))} of {len(p)}, "
              f"{int(np.sum((v_emb != v_ours) & far))} with |clearance| > {band:.2e}")
    except ImportError as e:
        print(f"embree: not installed ({e})")

    try:
        import mitsuba as mi
        mi.set_variant("scalar_rgb")
        desc = {"type": "scene"}
        for k, (c, r) in enumerate(spheres):
            desc[f"s{k}"] = {"type": "sphere", "center": c.tolist(), "radius": r}
        ms = mi.load_dict(desc)
        lens = np.linalg.norm(dirs, axis=1)
        rays = [mi.Ray3f(mi.Point3f(*oi), mi.Vector3f(*(di / n))) for oi, di, n in zip(o, dirs, lens)]
        for ray, n in zip(rays, lens):
            ray.maxt = float(n)
        hit, rate, t = median_rate(lambda: [ms.ray_test(ray) for ray in rays], len(p), repeats=3)
        v_mi = ~np.array([bool(h) for h in hit])
        far = np.abs(d_ours) > 1e-5
        print(f"mitsuba 3 ({mi.__version__}, scalar_rgb, analytic spheres, one Python call per ray): "
              f"{rate / 1e6:.3f} M rays/s ({t * 1e3:.1f} ms); "
              f"disagreements {int(np.sum(v_mi != v_ours))}, "
              f"{int(np.sum((v_mi != v_ours) & far))} with |clearance| > 1e-5")
        # The vectorised variant: every ray in one call, JIT-compiled through LLVM (the first
        # call compiles; the median is of the repeats after it), on one thread.
        import drjit as dr
        mi.set_variant("llvm_ad_rgb")
        dr.set_thread_count(1)
        ms = mi.load_dict(desc)
        col = lambda a: [mi.Float(np.ascontiguousarray(a[:, k])) for k in range(3)]
        unit = dirs / lens[:, None]
        wide = mi.Ray3f(mi.Point3f(*col(o)), mi.Vector3f(*col(unit)))
        wide.maxt = mi.Float(lens)
        run = lambda: np.array(ms.ray_test(wide), bool)
        run()
        hit, rate, t = median_rate(run, len(p))
        v_mi = ~hit
        print(f"mitsuba 3 (llvm_ad_rgb, analytic spheres, one vectorised call, 1 thread): "
              f"{rate / 1e6:.2f} M rays/s ({t * 1e3:.2f} ms); "
              f"disagreements {int(np.sum(v_mi != v_ours))}, "
              f"{int(np.sum((v_mi != v_ours) & far))} with |clearance| > 1e-5")
    except ImportError as e:
        print(f"mitsuba: not installed ({e})")


if __name__ == "__main__":
    main()
