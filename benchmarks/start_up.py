"""Start-up: how long commands that need no control code take, end to end.

Each command runs ``--repeat`` times in a fresh interpreter; the best time is
printed beside a bare ``python -c "import numpy, scipy.sparse"`` (the floor
any engine command pays) and the import of python-control (what these
commands must not pay).  Target: well under half a second.
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import time

COMMANDS = {
    "flaptui --help": ["-m", "flaptui", "--help"],
    "flaptui schema": ["-m", "flaptui", "schema"],
    "flaptui diff great-belt long-span-2400": [
        "-m",
        "flaptui",
        "diff",
        "great-belt",
        "long-span-2400",
    ],
    "flaptui modes great-belt --json": ["-m", "flaptui", "modes", "great-belt", "--json"],
}
FLOOR = ["-c", "import numpy, scipy.sparse"]
CONTROL = ["-c", "import control"]


def best(args: list[str], repeat: int) -> float:
    times = []
    for _ in range(repeat):
        clock = time.perf_counter()
        subprocess.run([sys.executable, *args], check=True, capture_output=True)
        times.append(time.perf_counter() - clock)
    return min(times)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=5)
    repeat = parser.parse_args().repeat
    floor = best(FLOOR, repeat)
    control = best(CONTROL, repeat)
    print(f"{'python -c import numpy, scipy.sparse':44s} {floor:6.2f} s  (floor)")
    print(f"{'python -c import control':44s} {control:6.2f} s  (what is avoided)")
    for name, args in COMMANDS.items():
        t = best(args, repeat)
        print(f"{name:44s} {t:6.2f} s  {t / floor:5.1f}x the floor")


if __name__ == "__main__":
    main()
