"""Markdown tables of the evaluation JSON, ours next to the paper's figures."""

from __future__ import annotations

FIDELITY_KEYS = ("r_precision_top1", "r_precision_top2", "r_precision_top3", "multimodal_distance", "fid", "diversity")
HEADERS = {"r_precision_top1": "R@1", "r_precision_top2": "R@2", "r_precision_top3": "R@3", "multimodal_distance": "MM dist",
           "fid": "FID", "diversity": "diversity", "success_rate": "success", "upright_success_rate": "success, no fall", "fall_rate": "falls", "reached_rate": "reached",
           "goal_error_m": "goal error m"}


def _cell(figure: dict | None) -> str:
    if figure is None:
        return "-"
    return f"{figure['mean']:.3f}" + ("" if figure["ci95"] is None else f" ± {figure['ci95']:.3f}")


def _paper(paper: dict | None, key: str) -> str:
    return "-" if not paper or key not in paper else f"{paper[key]:.3f}"


def markdown_table(rows: list[dict], keys: tuple[str, ...], with_paper: bool = True) -> str:
    """One line per row: our figure (mean ± 95% interval) and, in brackets, the paper's."""
    head = "| row | " + " | ".join(HEADERS[k] for k in keys) + " |"
    lines = [head, "|" + "---|" * (len(keys) + 1)]
    for row in rows:
        cells = []
        for k in keys:
            ours = _cell(row.get(k))
            cells.append(f"{ours} ({_paper(row.get('paper'), k)})" if with_paper else ours)
        lines.append(f"| {row['name']} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def waypoint_table(summary: dict) -> str:
    """Table 3's columns plus success without a fall, falls, reached and goal error, for every waypoint row."""
    keys = ("success_rate", "upright_success_rate", "fall_rate", "reached_rate", "goal_error_m")
    if "r_precision_top3" in summary["variants"][0]:
        keys += ("r_precision_top3", "multimodal_distance", "fid", "diversity")
    return markdown_table(summary["variants"], keys)


def instructions_table(summary: dict) -> str:
    """Tables 1/2/4's columns plus falls, for every instruction row."""
    return markdown_table(summary["rows"], FIDELITY_KEYS + ("fall_rate",))


def families_table(summary: dict, row: str) -> str:
    """Per motion family: the real clips' R@3 beside one physical row's episodes, falls, R@3 and tracking errors."""
    lines = ["| family | episodes | falls | R@3 | real R@3 | MPJPE mm | root error m |", "|---|---|---|---|---|---|---|"]
    for clip, rows in summary["families"].items():
        f = rows[row]
        cells = [f["episodes"], f"{f['fall_rate']:.2f}", f"{f['r_precision_top3']:.2f}", f"{rows['real clips']['r_precision_top3']:.2f}",
                 "-" if f["mpjpe_mm"] is None else f"{f['mpjpe_mm']:.0f}", "-" if f["root_error_m"] is None else f"{f['root_error_m']:.2f}"]
        lines.append(f"| {clip} | " + " | ".join(str(c) for c in cells) + " |")
    return "\n".join(lines)
