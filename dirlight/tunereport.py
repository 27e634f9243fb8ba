"""`dirlight tune`'s report: markdown and two PNG charts from the result dict of dirlight.tune.

- `<stem>_pareto.png`: the worst camera's error against bake seconds, lightmap bytes and frame ms,
  one dot per (bake, mode) measured, the Pareto front of each, the budget, the scene as shipped and
  the chosen pair marked;
- `<stem>_knobs.png`: per knob, the error and the cost along that knob with every other setting
  as chosen (the measured points only), the chosen value marked.
"""

from __future__ import annotations

from pathlib import Path

from dirlight.tune import METRICS

COSTS = (("bake_seconds", "bake s (2 processes)"), ("bytes", "lightmap bytes"), ("frame_ms", "frame ms at 1280x720"))


def _metric(result: dict) -> str:
    """The budget metric the charts plot: the first budget's."""
    return next(iter(result["budgets"]))


def pairs(result: dict) -> list[dict]:
    """Every measured (bake, mode) pair as a flat row."""
    out = []
    for row in result["evaluations"]:
        for mode, m in row["modes"].items():
            out.append({"label": row["label"], "point": row["point"], "mode": mode, "texels": row["texels"], **m})
    return out


def pareto(rows: list[dict], cost: str, metric: str) -> list[dict]:
    """The rows no other row beats in both `cost` and `metric`, by increasing cost."""
    front, best = [], float("inf")
    for r in sorted(rows, key=lambda r: (r[cost], r[metric])):
        if r[metric] < best:
            front.append(r)
            best = r[metric]
    return front


def _is(row: dict, point: dict, mode: str) -> bool:
    return row["point"] == point and row["mode"] == mode


def markdown(result: dict, charts: dict[str, str] | None = None) -> str:
    c, d = result["cost"], result["default_cost"]
    ch = result["chosen"]
    budgets = ", ".join(f"{METRICS[k]} <= {v:g}" for k, v in result["budgets"].items())
    verdict = "met" if result["met"] else "NOT met (the best configuration found is given)"
    lines = [f"# dirlight tune: {result['scene']}, {budgets}", "",
             f"Budget {verdict}. {result['bakes']['evaluated']} configurations measured, "
             f"{result['bakes']['made']} bakes made ({result['bakes']['reused']} reused), "
             f"{result['seconds'] / 60:.1f} min." + (f" Stopped early: {result['stopped']}." if result["stopped"] else ""),
             "", "## Chosen", "", "```toml", result["patch"].rstrip(), "```", "",
             "| | chosen | scene as shipped |", "|---|---|---|",
             f"| settings | density {ch['texel_density']:g}, {ch['samples']} samples, {ch['bounces']} bounces, "
             f"{ch['mode']}{_scales(ch)} | density {result['default']['texel_density']:g}, {result['default']['samples']} "
             f"samples, {result['default']['bounces']} bounces, {result['default']['mode']} |"]
    for k in METRICS:
        lines.append(f"| {METRICS[k]}, worst camera | {result['measured'][k]:.4f} (fresh bake) | "
                     f"{result['default_measured'][k]:.4f} |")
    model = result.get("bake_model")
    lines += [f"| bake s | {c['bake_seconds']:.1f} (fresh: {c['bake_seconds_fresh']:.1f}) | {d['bake_seconds']:.1f} |",
              f"| lightmap bytes | {c['bytes']:,} | {d['bytes']:,} |",
              f"| frame ms | {c['frame_ms']:.1f} | {d['frame_ms']:.1f} |", "",
              *([f"Bake seconds modelled as {model['seconds']:.2f} + {model['per_million_rays']:.3f} per M rays + "
                 f"{model['per_10k_texels']:.3f} per 10k texels (least squares over the bakes measured), what the "
                 "search ranks bake time by.", ""] if model else []),
              "## References", "", "| camera | spp | halves differ by: FLIP / rel. MAE / MAE 4x4 | resolves the budget |",
              "|---|---|---|---|"]
    for cam, r in result["references"].items():
        n = r["noise"]
        lines.append(f"| {cam} | {r['spp']} | {n['flip']:.4f} / {n['rel_mae']:.4f} / {n['rel_mae_block4']:.4f} | "
                     f"{'yes' if all(r['resolved'].values()) else 'NO'} |")
    if result["unresolved"]:
        lines += ["", "The reference cannot resolve " + "; ".join(f"{k} at {', '.join(v)}" for k, v in
                                                                   result["unresolved"].items())
                  + ": its halves differ by more than a third of the budget at the most spp allowed."]
    lines += ["", "## Search", "", "| phase | configuration | error / budget |", "|---|---|---|"]
    for t in result["trace"]:
        p = t["point"]
        lines.append(f"| {t['phase']} | density x{p['density']:g}, {p['samples']} samples, {p['bounces']} bounces"
                     f"{_mesh(p)}{', ' + t['mode'] if 'mode' in t else ''} | {t['excess']:.3f} |")
    lines += occluder_lines(result.get("occluders"))
    metric = _metric(result)
    lines += ["", f"## Every configuration measured (best mode of each; {METRICS[metric]} of the worst camera)", "",
              "| configuration | texels | bake s (model) | best mode | FLIP | rel. MAE | MAE 4x4 | bytes | frame ms |",
              "|---|---|---|---|---|---|---|---|---|"]
    for row in result["evaluations"]:
        mode = min(row["modes"], key=lambda m: (row["modes"][m]["excess"] > 1, row["modes"][m]["cost"]
                                                if row["modes"][m]["excess"] <= 1 else row["modes"][m]["excess"]))
        m = row["modes"][mode]
        secs = f"{row['bake_seconds']:.1f} ({row.get('bake_seconds_model', 0):.1f})"
        lines.append(f"| {row['label']} | {row['texels']} | {secs} | {mode} | {m['flip']:.4f} | "
                     f"{m['rel_mae']:.4f} | {m['rel_mae_block4']:.4f} | {m['bytes']:,} | {m['frame_ms']:.1f} |")
    if charts:
        lines += [""] + [f"![{k}]({Path(v).name})" for k, v in charts.items()]
    return "\n".join(lines) + "\n"


def occluder_lines(occ: dict | None) -> list[str]:
    """The --occluders phase: region error per character level of detail x pass scale, per grid."""
    if not occ:
        return []
    out = ["", "## Dynamic occluders (shadow region of posed frames; chosen: the cheapest within the budget of the finest)"]
    for k in ("characters", "props"):
        if occ.get(k) and "skipped" in occ[k]:
            out += ["", f"{k.capitalize()}: not tuned, {occ[k]['skipped']}."]
    c = occ.get("characters")
    if c and "chosen" in c:
        out += ["", f"Characters, camera `{c['camera']}`, poses {', '.join(f'{t:.2f}' for t in c['poses'])} s: "
                f"{c['chosen']['spheres']} primitives, occluder passes at 1/{c['chosen']['scale']} "
                f"(as shipped: {', '.join(map(str, c['default']['spheres']))} primitives, 1/{c['default']['scale']}).", "",
                "| primitives | pass scale | region rel. MAE | region FLIP |", "|---|---|---|---|"]
        out += [f"| {r['spheres']} | 1/{r['scale']} | {r['rel_mae']:.4f} | {r['flip']:.4f} |" for r in c["rows"]]
    p = occ.get("props")
    if p and "chosen" in p:
        out += ["", f"Props, camera `{p['camera']}`, times {', '.join(f'{t:g}' for t in p['times'])} s: grid "
                f"{p['chosen']['prop_resolution']} (as shipped: {p['default']['prop_resolution'] or 32}).", "",
                "| grid | bytes | region rel. MAE | region FLIP |", "|---|---|---|---|"]
        out += [f"| {r['resolution']} | {r['bytes']:,} | {r['rel_mae']:.4f} | {r['flip']:.4f} |" for r in p["rows"]]
    return out


def _scales(ch: dict) -> str:
    probes = ch.get("reflection_probes")
    return ("" if probes is None else f", reflection probes {probes}²" if probes else ", no reflection probes") + \
        "".join(f", {n} x{s:g}" for n, s in sorted(ch["texel_scale"].items()))


def _mesh(p: dict) -> str:
    return (f", probes {p['probes']}²" if p.get("probes") else "") + "".join(f", {n} x{2.0 ** k:g}" for n, k in p["mesh"])


def write_charts(result: dict, outdir: Path, stem: str) -> dict[str, str]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    outdir.mkdir(parents=True, exist_ok=True)
    metric = _metric(result)
    rows = pairs(result)
    chosen_point, chosen_mode = result["point"], result["chosen"]["mode"]
    default_mode = result["default"]["mode"]
    default_point = result["default_point"]
    budget = result["budgets"][metric]
    out = {}
    fig, axes = plt.subplots(1, 3, figsize=(15, 4.4))
    for ax, (cost, name) in zip(axes, COSTS, strict=True):
        ax.scatter([r[cost] for r in rows], [r[metric] for r in rows], s=10, c="0.6", label="(bake, mode) measured")
        f = pareto(rows, cost, metric)
        ax.plot([r[cost] for r in f], [r[metric] for r in f], "-o", ms=3, c="C0", label="Pareto front")
        for r in rows:
            if _is(r, chosen_point, chosen_mode):
                ax.scatter(r[cost], r[metric], s=140, marker="*", c="C3", zorder=5, label=f"chosen ({chosen_mode})")
            if _is(r, default_point, default_mode):
                ax.scatter(r[cost], r[metric], s=70, marker="s", facecolors="none", edgecolors="k", zorder=5,
                           label=f"as shipped ({default_mode})")
        ax.axhline(budget, ls="--", c="C2", lw=1, label="budget")
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xlabel(name)
        ax.set_ylabel(f"{METRICS[metric]}, worst camera")
        ax.grid(True, which="both", alpha=0.3)
    axes[0].legend(fontsize=7)
    fig.suptitle(f"dirlight tune {result['scene']}: error against each cost")
    fig.tight_layout()
    out["pareto"] = str(outdir / f"{stem}_pareto.png")
    fig.savefig(out["pareto"], dpi=100)
    plt.close(fig)

    knobs = ("density", "samples", "bounces") + (("probes",) if chosen_point.get("probes") else ())
    fig, axes = plt.subplots(1, len(knobs) + 1, figsize=(16, 4))
    for ax, knob in zip(axes, knobs, strict=False):
        line = [r for r in rows if r["mode"] == chosen_mode and all(r["point"].get(k) == chosen_point.get(k) for k in
                                                                     ("density", "samples", "bounces", "mesh", "probes")
                                                                     if k != knob)]
        line.sort(key=lambda r: r["point"][knob])
        xs = [r["point"][knob] for r in line]
        ax.plot(xs, [r[metric] for r in line], "-o", c="C0", label=METRICS[metric])
        ax.axvline(chosen_point[knob], c="C3", lw=1, label="chosen")
        ax.axhline(budget, ls="--", c="C2", lw=1)
        ax.set_xlabel(knob + (" (x scene's texel density)" if knob == "density" else
                              " (reflection probe texels a side)" if knob == "probes" else ""))
        ax.set_ylabel(f"{METRICS[metric]} ({chosen_mode})")
        ax2 = ax.twinx()
        ax2.plot(xs, [r["bake_seconds"] for r in line], "--s", c="C1", ms=3, label="bake s")
        ax2.set_ylabel("bake s", color="C1")
        ax.grid(True, alpha=0.3)
    ax = axes[-1]  # the representation, on the chosen bake
    line = [r for r in rows if r["point"] == chosen_point]
    ax.bar(range(len(line)), [r[metric] for r in line], color=["C3" if r["mode"] == chosen_mode else "C0" for r in line])
    ax.set_xticks(range(len(line)), [r["mode"] for r in line], rotation=45, fontsize=7)
    ax.axhline(budget, ls="--", c="C2", lw=1)
    ax.set_ylabel(METRICS[metric])
    ax.set_title("mode, on the chosen bake", fontsize=9)
    fig.suptitle(f"dirlight tune {result['scene']}: each knob through the chosen point")
    fig.tight_layout()
    out["knobs"] = str(outdir / f"{stem}_knobs.png")
    fig.savefig(out["knobs"], dpi=100)
    plt.close(fig)
    return out
