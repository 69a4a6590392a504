"""The plotting layer: result objects into plotext figures.

Every function draws onto a plotext-like object ``plt`` (the `plotext` module
for the CLI, ``PlotextPlot.plt`` in the app), so both faces show the same
figures.  Results come in their JSON form (``result.to_dict()``, or as stored
in a session), so a reopened session draws without recomputing.  No
numerics here: the results carry everything drawn.  Text taken from a
result (labels, names) is passed through `flaptui.text.printable`, so a
stored result can put no escape sequence on the terminal.
"""

from __future__ import annotations

from typing import Any

from flaptui.text import printable


def mode_shapes(plt: Any, result: dict, indices: list[int]) -> None:
    """Mode shapes along the bridge, one curve per mode (1-based indices)."""
    x_km = [x / 1000 for x in result["nodes_x"]]
    for index in indices:
        mode = result["modes"][index - 1]
        plt.plot(
            x_km,
            mode["shape"],
            label=printable(f"{mode['index']}: {mode['frequency_hz']:.3f} Hz {mode['label']}"),
            marker="braille",
        )
    for start, _ in result["span_bounds"][1:]:
        plt.vline(start / 1000, "gray")
    plt.title("Mode shapes")
    plt.xlabel("position along the bridge (km)")
    plt.ylabel("normalised displacement")


def render(draw: Any, *args: Any, width: int = 100, height: int = 22, color: bool = True) -> str:
    """Draw a figure with the plotext module and return it as text."""
    import plotext

    plotext.main()  # leave any subplot of the previous figure before clearing
    plotext.clear_figure()
    plotext.plotsize(width, height)
    plotext.theme("clear")
    draw(plotext, *args)
    text = plotext.build()
    return text if color else plotext.uncolorize(text)


def critical_words(critical: dict) -> str:
    """``"flutter 77.4 m/s"``: how a critical speed reads on screen."""
    return f"{printable(critical['kind'])} {critical['speed']:.1f} m/s"


def root_locus(plt: Any, result: dict, count: int = 8) -> None:
    """Real part against frequency of the least damped branches (paper Figs 6, 8, 12a)."""
    for branch in _interesting_branches(result, count):
        plt.scatter(
            branch["real"],
            branch["frequency_hz"],
            marker="dot",
            label=printable(branch["label"].split()[0]),
        )
    for c in result["critical"]:
        plt.scatter([0.0], [c["frequency_hz"]], marker="x", label=critical_words(c))
    plt.vline(0.0, "gray")
    plt.title("Root locus over wind speed")
    plt.xlabel("real part (1/s)")
    plt.ylabel("frequency (Hz)")


def frequency_vs_speed(plt: Any, result: dict, count: int = 6) -> None:
    """Frequency of the least damped branches against wind speed (paper Fig. 12b)."""
    for branch in _interesting_branches(result, count):
        plt.plot(
            branch["speeds"], branch["frequency_hz"], label=printable(branch["label"].split()[0])
        )
    for c in result["critical"]:
        plt.vline(c["speed"], "red")
    plt.title("Frequency against wind speed")
    plt.xlabel("wind speed (m/s)")
    plt.ylabel("frequency (Hz)")


def damping_vs_speed(plt: Any, result: dict, count: int = 6) -> None:
    """Damping ratio of the least damped branches against wind speed (paper Fig. 12b)."""
    for branch in _interesting_branches(result, count):
        plt.plot(
            branch["speeds"], branch["damping_ratio"], label=printable(branch["label"].split()[0])
        )
    plt.hline(0.0, "gray")
    for c in result["critical"]:
        plt.vline(c["speed"], "red")
    plt.title("Damping ratio against wind speed (unstable below zero)")
    plt.xlabel("wind speed (m/s)")
    plt.ylabel("damping ratio")


def _interesting_branches(result: dict, count: int) -> list[dict]:
    """The branches that reach the lowest damping (the ones a user looks at)."""
    ranked = sorted(result["branches"], key=lambda b: min(b["damping_ratio"]))
    return ranked[:count]


def crossing_shape(plt: Any, result: dict, index: int) -> None:
    """Amplitude of heave (v/b) and pitch along the span at a critical speed (Fig. 13)."""
    critical = result["critical"][index]
    shape = critical.get("shape") or {}
    if "x" not in shape:
        plt.title(f"{critical_words(critical)}: section model, no span-wise shape")
        return
    x_km = [x / 1000 for x in shape["x"]]
    plt.plot(x_km, shape["heave_over_b"], label="heave |v|/b", marker="braille")
    plt.plot(x_km, shape["pitch"], label="pitch |theta|", marker="braille")
    plt.title(f"Mode shape at {critical_words(critical)} ({printable(critical['branch'])})")
    plt.xlabel("position along the bridge (km)")
    plt.ylabel("normalised amplitude")


def plant_poles(plt: Any, plant: dict) -> None:
    """Poles of a plant (real part against frequency), unstable ones marked."""
    real, imag = plant["poles"]["real"], plant["poles"]["imag"]
    upper = [(r, i / (2 * 3.141592653589793)) for r, i in zip(real, imag, strict=True) if i >= 0]
    plt.scatter([r for r, _ in upper], [f for _, f in upper], marker="dot", label="poles")
    bad = [(r, f) for r, f in upper if r > 0]
    if bad:
        plt.scatter([r for r, _ in bad], [f for _, f in bad], marker="x", label="unstable")
    plt.vline(0.0, "gray")
    plt.title(printable(f"Plant poles at {plant['speed']:g} m/s ({plant['order']} states)"))
    plt.xlabel("real part (1/s)")
    plt.ylabel("frequency (Hz)")


def plant_response(plt: Any, result: dict) -> None:
    """Magnitude of one plant channel against frequency (log axes)."""
    response = result["response"]
    plt.plot(response["frequency_hz"], response["magnitude"], marker="braille")
    plt.xscale("log")
    plt.yscale("log")
    plt.title(
        printable(f"|{response['output']} / {response['input']}| at {result['speed']:g} m/s")
    )
    plt.xlabel("frequency (Hz)")
    plt.ylabel("magnitude (rad/rad)")


# --------------------------------------------------------------------------
# Tables: the same rows in the CLI, the app and the report
# --------------------------------------------------------------------------

MODE_COLUMNS = ("#", "frequency (Hz)", "period (s)", "kind", "symmetry", "label")
CRITICAL_COLUMNS = ("kind", "speed (m/s)", "frequency (Hz)", "branch", "p-k exact C(k) (m/s)")


def mode_rows(result: dict) -> list[tuple[str, ...]]:
    return [
        (
            str(m["index"]),
            f"{m['frequency_hz']:.4f}",
            f"{m['period_s']:.2f}",
            printable(m["kind"]),
            printable(m["symmetry"]),
            printable(m["label"].split()[0]),
        )
        for m in result["modes"]
    ]


def critical_rows(result: dict) -> list[tuple[str, ...]]:
    return [
        (
            printable(c["kind"]),
            f"{c['speed']:.2f}",
            f"{c['frequency_hz']:.4f}",
            printable(c["branch"]),
            "" if c.get("pk_speed") is None else f"{c['pk_speed']:.2f}",
        )
        for c in result["critical"]
    ]


# --------------------------------------------------------------------------
# Robust control and simulation
# --------------------------------------------------------------------------


def _finite_points(xs: list[float], ys: list[float | None]) -> tuple[list[float], list[float]]:
    pairs = [(x, y) for x, y in zip(xs, ys, strict=False) if y is not None]
    return [x for x, _ in pairs], [y for _, y in pairs]


def robustness(plt: Any, results: list[dict], labels: list[str] | None = None) -> None:
    """Robustness index gamma against wind speed, several designs overlaid (Figs 15a, 16).

    A missing point means no stabilising controller (gamma infinite). The
    open-loop critical speeds of the first result are marked.
    """
    for i, result in enumerate(results):
        label = labels[i] if labels else result["design"]
        xs, ys = _finite_points(result["speeds"], result["gamma"])
        plt.plot(xs, ys, label=printable(label), marker="braille")
        if result.get("gamma_reduced"):
            xs, ys = _finite_points(result["speeds"], result["gamma_reduced"])
            plt.plot(xs, ys, label=printable(f"{label}, reduced"), marker="braille")
    open_loop = (results[0].get("open_loop") or {}) if results else {}
    for kind in ("flutter", "divergence"):
        speed = open_loop.get(kind)
        if speed:
            plt.vline(speed, "red")
    plt.yscale("log")
    plt.title("Robustness index gamma against wind speed (open-loop critical speeds in red)")
    plt.xlabel("wind speed (m/s)")
    plt.ylabel("gamma")


def magnitude_map(plt: Any, data: dict) -> None:
    """Largest magnitude of every controller entry (paper Fig. 18), as a heat map."""
    data = data.get("map", data)
    plt.matrix_plot(data["magnitude"])
    plt.title(
        f"Controller: max |K_ij| over frequency ({len(data['magnitude'])} x "
        f"{len(data['magnitude'][0]) if data['magnitude'] else 0})"
    )
    plt.xlabel("input (deck pitch of flapped element)")
    plt.ylabel("output (flap)")


def time_histories(plt: Any, data: dict, signal: str = "pitch_mid_deg") -> None:
    """Open- and closed-loop histories of one signal (paper Fig. 19)."""
    for loop in ("open_loop", "closed_loop"):
        plt.plot(data[loop]["time"], data[loop][signal], label=loop.replace("_", " "))
    plt.title(f"{signal.replace('_', ' ')} at {data['speed']:g} m/s")
    plt.xlabel("time (s)")


def flap_histories(plt: Any, data: dict) -> None:
    """Flap angles of the chosen flaps and their largest magnitude (paper Fig. 20)."""
    closed = data["closed_loop"]
    for name, values in closed.get("flaps", {}).items():
        plt.plot(closed["time"], values, label=printable(name))
    plt.hline(15.0, "red")
    plt.hline(-15.0, "red")
    plt.title(f"Flap angles (deg) at {data['speed']:g} m/s; thin-aerofoil limit 15 deg in red")
    plt.xlabel("time (s)")


def layout(plt: Any, data: dict) -> None:
    """Gamma against speed for each flap count, with the target (flap-layout study)."""
    for row in data["rows"]:
        xs, ys = _finite_points(data["speeds"], row["gamma"])
        limit = row.get("limit_speed")
        tag = f"{row['count']} flaps" + (f": {limit:.1f} m/s" if limit else "")
        plt.plot(xs, ys, label=tag, marker="braille")
    plt.hline(data["target_gamma"], "red")
    plt.yscale("log")
    plt.title(f"Flap-layout study: gamma against wind speed (target {data['target_gamma']:g})")
    plt.xlabel("wind speed (m/s)")
    plt.ylabel("gamma")


def controller_entries(plt: Any, data: dict) -> None:
    """Magnitude of chosen controller entries against frequency (paper Fig. 17)."""
    response = data["response"]
    for pair in response["pairs"]:
        plt.plot(
            response["frequency_hz"],
            pair["magnitude"],
            label=printable(f"{pair['output']}/{pair['input']}"),
        )
    plt.xscale("log")
    plt.title(f"Controller entries at {data['speed']:g} m/s")
    plt.xlabel("frequency (Hz)")
    plt.ylabel("|K| (rad/rad)")


def study_targets(plt: Any, data: dict) -> None:
    """Target speed against the first varied key, one curve per value of the second."""
    varied = data["varied"]
    if not varied:
        return
    first = varied[0]
    second = varied[1] if len(varied) > 1 else None
    groups: dict[Any, list[tuple[Any, float]]] = {}
    for point in data["points"]:
        if point.get("target_speed") is None:
            continue
        key = point["params"].get(second) if second else None
        groups.setdefault(key, []).append((point["params"][first], point["target_speed"]))
    for key, pairs in groups.items():
        pairs.sort(key=lambda p: p[0])
        xs = [p[0] for p in pairs]
        numeric = all(isinstance(x, int | float) for x in xs)
        label = printable(f"{second} = {key}") if second else "target speed"
        if numeric:
            plt.plot(xs, [p[1] for p in pairs], label=label, marker="braille")
        else:
            plt.bar([printable(x) for x in xs], [p[1] for p in pairs], label=label)
    target = printable(data.get("settings", {}).get("target_gamma"))
    plt.title(f"Highest wind speed with gamma below {target}")
    plt.xlabel(printable(first))
    plt.ylabel("target speed (m/s)")
