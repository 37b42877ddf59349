"""The float32 GEMM peak of the BLAS libraries beside the project, for `dac bench learner`: NumPy's
OpenBLAS and PyTorch's CPU kernels, measured the way the bench measures its own kernel, so that
the fraction of the peak it reports is not just against the gemm crate the update runs on.

--threads products run at once, one per Python thread (both libraries release the GIL while they
multiply), each library on one thread per product; the rate of each square size 128-1024 is the
median over --rounds, and the peak the best size's. As a script it speaks the helper protocol of
dac_reference.py with a single round: {"ready": true}, then for "round" one line of
{"peaks": [{"library", "size", "gflops"}, ...]}.
"""

import argparse
import json
import os
import sys
import threading
import time

SIZES = (128, 256, 512, 1024)


def rate(multiply, threads, size, rounds, make):
    """Median GFLOP/s of `threads` concurrent size^3 products."""
    a = make(size)
    outs = [make(size) for _ in range(threads)]
    products = max(1, 100_000_000 // (2 * size**3))

    def work(out):
        for _ in range(products):
            multiply(a, out)

    def one_round():
        workers = [threading.Thread(target=work, args=(out,)) for out in outs]
        start = time.perf_counter()
        for w in workers:
            w.start()
        for w in workers:
            w.join()
        return threads * products * 2.0 * size**3 / (time.perf_counter() - start) / 1e9

    one_round()  # warm-up
    rates = sorted(one_round() for _ in range(rounds))
    return rates[len(rates) // 2]


def main():
    parser = argparse.ArgumentParser()
    parser.add_argument("--threads", type=int, default=1)
    parser.add_argument("--rounds", type=int, default=5)
    args = parser.parse_args()
    # One BLAS thread per product, set before the libraries start their pools.
    for var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
        os.environ[var] = "1"
    import numpy as np

    libraries = {
        "numpy (OpenBLAS)": (
            lambda a, out: np.matmul(a, a, out=out),
            lambda n: np.random.default_rng(0).random((n, n), dtype=np.float32),
        ),
    }
    try:  # PyTorch comes with launch_scripts/setup.sh --with-torch only.
        import torch
    except ImportError:
        torch = None
    if torch is not None:
        torch.set_num_threads(1)
        libraries["pytorch"] = (
            lambda a, out: torch.mm(a, a, out=out),
            lambda n: torch.rand((n, n), generator=torch.Generator().manual_seed(0)),
        )
    print(json.dumps({"ready": True}), flush=True)
    if sys.stdin.readline().strip() != "round":
        return
    peaks = []
    for library, (multiply, make) in libraries.items():
        rates = {size: rate(multiply, args.threads, size, args.rounds, make) for size in SIZES}
        size = max(rates, key=rates.get)
        peaks.append({"library": library, "size": size, "gflops": rates[size]})
    print(json.dumps({"peaks": peaks}), flush=True)


if __name__ == "__main__":
    main()
