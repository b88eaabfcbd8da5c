import hashlib, sys, glob, numpy as np
for d in sys.argv[1:]:
    h = hashlib.sha1()
    for f in sorted(glob.glob(f"{d}/**/*.npz", recursive=True)):
        z = np.load(f)
        for k in sorted(z.files):
            h.update(np.ascontiguousarray(z[k]).tobytes())
    print(d, h.hexdigest()[:12])
