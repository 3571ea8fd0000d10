"""Tables and figures of `accessibot analyse`: Markdown, CSV, LaTeX and box plots.

Everything is rendered from the result dict of :func:`services.study.analyse.analyse`, so the
printed tables, the files and the JSON cannot disagree.
"""

from __future__ import annotations

import csv
import logging
from pathlib import Path

from schemas.vocab import BEHAVIOUR_TYPES, LEVELS

log = logging.getLogger(__name__)
NAMES = {"non_aware": "non-aware", "aware": "aware"}


def _num(x, fmt: str = "{:.2f}") -> str:
    return "n/a" if x is None else fmt.format(x)


def _p(x) -> str:
    return "n/a" if x is None else ("< 0.001" if x < 0.001 else f"{x:.3f}")


def _test(t: dict) -> str:
    if t.get("z") is None:
        return f"n/a ({t.get('reason')})"
    p = _p(t["p"])
    return (
        f"z = {t['z']:.2f}, p {p if p.startswith('<') else '= ' + p}, r = {t['r']:.2f} "
        f"(N = {t['n_pairs']})"
    )


def viii_rows(res: dict) -> list[list[str]]:
    t = res["table_viii"]
    rows = []
    for lv in list(reversed(LEVELS)) + ["total"]:
        row = [lv if lv != "total" else "Total"]
        for bt in BEHAVIOUR_TYPES:
            n = t["totals"][bt][lv]
            pct = t["percent"][bt].get(lv) if lv != "total" else (100.0 if n else None)
            row.append(f"{n} ({_num(pct, '{:.1f}')} %)")
        rows.append(row)
    return rows


def ix_rows(res: dict) -> list[list[str]]:
    t = res["table_ix"]
    rows = []
    for c, e in t["constructs"].items():
        cells = [c + (" (left out)" if e["excluded"] else "")]
        for bt in BEHAVIOUR_TYPES:
            a = e["cronbach_alpha"][bt]["alpha"]
            cells.append(f"{_num(e['mean'][bt])} ± {_num(e['sd'][bt])} (α {_num(a)})")
        w = e["wilcoxon"]
        cells.append("NA" if e["excluded"] else f"{_p(w['p'])} (z {_num(w['z'])})")
        rows.append(cells)
    if t["constructs"]:
        o = t["overall"]
        rows.append(
            ["Overall"]
            + [f"{_num(o['mean'][bt])} ± {_num(o['sd'][bt])}" for bt in BEHAVIOUR_TYPES]
            + [f"{_p(o['wilcoxon']['p'])} (z {_num(o['wilcoxon']['z'])})"]
        )
    return rows


VIII_HEAD = ["level", "poses, non-aware", "poses, aware"]
IX_HEAD = ["construct", "non-aware mean ± SD (α)", "aware mean ± SD (α)", "Wilcoxon p (z)"]


def _md_table(head: list[str], rows: list[list[str]]) -> str:
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    lines += ["| " + " | ".join(r) + " |" for r in rows]
    return "\n".join(lines)


def markdown(res: dict) -> str:
    """The study's tables as Markdown (what `analyse` prints)."""
    t8, sr, t9, ca = res["table_viii"], res["self_report"], res["table_ix"], res["coder_agreement"]
    out = [
        f"# Study {res['study_dir']}: {len(res['participants'])} participants, "
        f"{res['sessions']} sessions ({res['method']} poses)",
        "",
        "## Table VIII: poses per accessibility level",
        "",
        _md_table(VIII_HEAD, viii_rows(res)),
        "",
        f"Per-participant mean level, aware - non-aware: {_test(t8['wilcoxon'])}; "
        f"{t8['wilcoxon']['n_higher']} higher, {t8['wilcoxon']['n_lower']} lower.",
        "",
        "## Self-report against the stages' most frequent level",
        "",
    ]
    if sr.get("percent_matched") is None:
        out.append(f"n/a ({sr.get('reason')})")
    else:
        per = ", ".join(
            f"point {k}: {_num(v['percent_matched'], '{:.0f}')} % of {v['n']}"
            for k, v in sr["per_point"].items()
        )
        out.append(
            f"{sr['percent_matched']:.0f} % of {sr['n_pairs']} stages matched ({per}); "
            f"system - self-report: {_test(sr['wilcoxon'])}."
        )
    out += ["", "## Table IX: questionnaire constructs", ""]
    out.append(_md_table(IX_HEAD, ix_rows(res)) if t9["constructs"] else f"n/a ({t9['reason']})")
    out += ["", "## Agreement with the coders (Table V)", ""]
    if not ca.get("system_vs_coder"):
        out.append(f"n/a ({ca.get('reason')})")
    else:
        for name, a in ca["system_vs_coder"].items():
            if a.get("n_poses"):
                out.append(
                    f"- system vs {name}: level {100 * a['level_agreement']:.1f} %, finer "
                    f"{100 * a['finer_agreement']:.1f} %, kappa {_num(a['kappa_level'])} "
                    f"({a['n_poses']} poses)"
                )
        ic = ca.get("inter_coder")
        out.append(
            f"- between coders {', '.join(ic['coders'])}: level "
            f"{100 * ic['level_agreement']:.1f} %, finer {100 * ic['finer_agreement']:.1f} %"
            f", kappa {_num(ic['kappa_level'])} ({ic['n_poses']} poses)"
            if ic
            else f"- between coders: n/a ({ca.get('reason')})"
        )
    return "\n".join(out) + "\n"


def _latex_table(head: list[str], rows: list[list[str]], caption: str) -> str:
    def esc(s: str) -> str:
        return (
            s.replace("%", r"\%")
            .replace("±", r"$\pm$")
            .replace("α", r"$\alpha$")
            .replace("<", r"$<$")
            .replace("_", r"\_")
        )

    lines = [
        r"\begin{table}[t]",
        r"\centering",
        f"\\caption{{{caption}}}",
        r"\begin{tabular}{l" + "c" * (len(head) - 1) + "}",
        r"\hline",
        " & ".join(map(esc, head)) + r" \\",
        r"\hline",
    ]
    lines += [" & ".join(map(esc, r)) + r" \\" for r in rows]
    lines += [r"\hline", r"\end{tabular}", r"\end{table}"]
    return "\n".join(lines) + "\n"


def _write_csv(path: Path, head: list[str], rows: list[list]) -> None:
    with open(path, "w", newline="", encoding="utf-8") as f:
        w = csv.writer(f)
        w.writerow(head)
        w.writerows(rows)


def write_outputs(res: dict, out: Path, *, latex: bool = False) -> list[Path]:
    """tables.md, table_viii.csv, table_ix.csv, stage_levels.csv, box plots (and .tex)."""
    out.mkdir(parents=True, exist_ok=True)
    written = [out / "tables.md"]
    written[0].write_text(markdown(res), encoding="utf-8")
    t8 = res["table_viii"]
    _write_csv(
        out / "table_viii.csv",
        [
            "participant_id",
            "behaviour_type",
            *reversed(LEVELS),
            "total",
            "mean_level",
            "most_frequent",
        ],
        [
            [
                r["participant_id"],
                r["behaviour_type"],
                *(r[lv] for lv in reversed(LEVELS)),
                r["total"],
                r["mean_level"],
                r["most_frequent"],
            ]
            for r in t8["per_participant"]
        ],
    )
    cons = res["table_ix"]["constructs"]
    _write_csv(
        out / "table_ix.csv",
        [
            "construct",
            "behaviour_type",
            "mean",
            "sd",
            "n",
            "cronbach_alpha",
            "excluded",
            "wilcoxon_z",
            "wilcoxon_p",
            "effect_r",
        ],
        [
            [
                c,
                bt,
                e["mean"][bt],
                e["sd"][bt],
                e["n"][bt],
                e["cronbach_alpha"][bt]["alpha"],
                e["excluded"],
                e["wilcoxon"]["z"],
                e["wilcoxon"]["p"],
                e["wilcoxon"]["r"],
            ]
            for c, e in cons.items()
            for bt in BEHAVIOUR_TYPES
        ],
    )
    _write_csv(
        out / "stage_levels.csv",
        ["participant_id", "behaviour_type", "scenario", "stage", "n_poses", "most_frequent"],
        [
            [
                r[k]
                for k in (
                    "participant_id",
                    "behaviour_type",
                    "scenario",
                    "stage",
                    "n_poses",
                    "most_frequent",
                )
            ]
            for r in res["stage_levels"]
        ],
    )
    written += [out / "table_viii.csv", out / "table_ix.csv", out / "stage_levels.csv"]
    if latex:
        (out / "tables.tex").write_text(
            _latex_table(VIII_HEAD, viii_rows(res), "Participant accessibility levels")
            + "\n"
            + _latex_table(IX_HEAD, ix_rows(res), "Mean questionnaire construct results"),
            encoding="utf-8",
        )
        written.append(out / "tables.tex")
    written += box_plots(res, out)
    return written


def box_plots(res: dict, out: Path) -> list[Path]:
    """levels_box.png (per-participant mean level) and constructs_box.png, per behaviour type."""
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        log.warning("matplotlib is not installed: no box plots (install the 'tools' extra)")
        return []
    paths = []
    rows = res["table_viii"]["per_participant"]
    data = [
        [r["mean_level"] for r in rows if r["behaviour_type"] == bt and r["mean_level"]]
        for bt in BEHAVIOUR_TYPES
    ]
    fig, ax = plt.subplots(figsize=(4, 3.5))
    ax.boxplot(data, tick_labels=[NAMES[bt] for bt in BEHAVIOUR_TYPES])
    ax.set_ylabel("participant's mean level (I=1 .. IV=4)")
    ax.set_ylim(0.8, 4.2)
    fig.tight_layout()
    paths.append(out / "levels_box.png")
    fig.savefig(paths[-1], dpi=100)
    plt.close(fig)
    scores = res["table_ix"].get("scores") or {}
    if scores:
        names = list(scores)
        fig, ax = plt.subplots(figsize=(10, 3.8))
        for k, bt in enumerate(BEHAVIOUR_TYPES):
            pos = [i * 3 + k for i in range(len(names))]
            ax.boxplot(
                [list(scores[c][bt].values()) or [float("nan")] for c in names],
                positions=pos,
                widths=0.8,
                patch_artist=True,
                boxprops={"facecolor": ("#bbbbbb", "#7fb3d5")[k]},
            )
        ax.set_xticks([i * 3 + 0.5 for i in range(len(names))], names, rotation=30)
        ax.set_ylabel("construct score (1-5), grey non-aware, blue aware")
        fig.tight_layout()
        paths.append(out / "constructs_box.png")
        fig.savefig(paths[-1], dpi=100)
        plt.close(fig)
    return paths
