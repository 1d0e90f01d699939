"""Start-up: `import ncsbdd` and `ncsbdd --help` against `python -c pass` in the same run.

    python -m benchmarks.bench_startup [--repeat K]

Each command runs K times in a fresh interpreter, interleaved with the baselines so that the
machine's load falls on all of them alike; the table gives the medians and each one net of
`python -c pass` (the interpreter's own start) and of `import numpy` (the floor of any numpy
library). Also lists the heavy modules `import ncsbdd` leaves unloaded (they load on first use).
"""

from __future__ import annotations

import argparse
import shutil
import statistics
import subprocess
import sys
import time

from .cases import save_results

#: modules `import ncsbdd` must not load: each costs tens of ms and is needed by some calls only
LAZY = ("scipy", "lark", "matplotlib", "dask", "networkx", "tqdm", "asyncio", "dd",
        "concurrent.futures.process")


def _wall(cmd: list[str]) -> float:
    t0 = time.perf_counter()
    subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    return time.perf_counter() - t0


def measure(repeat: int = 15) -> dict:
    """Median wall seconds of each start-up command, interleaved run by run."""
    py = sys.executable
    cli = shutil.which("ncsbdd")
    cmds = {"python -c pass": [py, "-c", "pass"], "import numpy": [py, "-c", "import numpy"],
            "import ncsbdd": [py, "-c", "import ncsbdd"]}
    cmds["ncsbdd --help"] = [cli, "--help"] if cli else [py, "-m", "ncsbdd.cli", "--help"]
    times: dict[str, list[float]] = {k: [] for k in cmds}
    for _ in range(repeat):
        for name, cmd in cmds.items():
            times[name].append(_wall(cmd))
    loaded = subprocess.run([py, "-c", "import sys, ncsbdd; print(' '.join(sorted(sys.modules)))"],
                            check=True, capture_output=True, text=True).stdout.split()
    med = {k: statistics.median(v) for k, v in times.items()}
    return {"median_seconds": med, "min_seconds": {k: min(v) for k, v in times.items()}, "repeat": repeat,
            "net_of_python": {k: med[k] - med["python -c pass"] for k in med},
            "net_of_numpy": {k: med[k] - med["import numpy"] for k in ("import ncsbdd", "ncsbdd --help")},
            "lazy_modules_loaded": [m for m in LAZY if m in loaded]}


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="python -m benchmarks.bench_startup")
    parser.add_argument("--repeat", type=int, default=15)
    args = parser.parse_args(argv)
    r = measure(args.repeat)
    print(f"start-up, median of {r['repeat']} fresh interpreters (baseline: python -c pass, same run)")
    print(f"{'command':>16} {'median s':>9} {'min s':>7} {'net of python':>14}")
    for name, t in r["median_seconds"].items():
        print(f"{name:>16} {t:>9.3f} {r['min_seconds'][name]:>7.3f} {r['net_of_python'][name]:>14.3f}")
    print(f"net of `import numpy`: import ncsbdd {r['net_of_numpy']['import ncsbdd']:.3f} s, "
          f"ncsbdd --help {r['net_of_numpy']['ncsbdd --help']:.3f} s")
    print(f"heavy modules loaded by `import ncsbdd`: {', '.join(r['lazy_modules_loaded']) or 'none'}")
    save_results("startup", r)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
