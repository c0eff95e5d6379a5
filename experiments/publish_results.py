"""Copy an experiment folder's tables and figures into the repository and index them.

    python experiments/publish_results.py experiments_out/cpu experiments/results/cpu

Copies `*.md`, `*.csv` and `*.png` (not runs, data or recordings) and writes `DEST/README.md`:
every table's markdown, in recipe order, with its figures, exactly as the recipes wrote them.
"""

import argparse
import shutil
import sys
from pathlib import Path

ORDER = ("summary", "table1", "table2", "table3", "fig4", "fig5", "occlusion")
FIGURES = {"table1": ["table1_pr_curves"], "table3": ["table3_pr_curves"], "fig4": ["fig4"],
           "fig5": ["fig5"], "occlusion": ["occlusion"]}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("source", type=Path, help="the experiments' --out folder")
    parser.add_argument("dest", type=Path, help="where the results go in the repository")
    args = parser.parse_args()
    present = [name for name in ORDER if (args.source / f"{name}.md").exists()]
    if not present:
        print(f"{args.source}: no result tables (run python -m roar_lab.experiments first)",
              file=sys.stderr)
        return 1
    args.dest.mkdir(parents=True, exist_ok=True)
    for path in sorted(args.source.glob("*")):
        if path.suffix in (".md", ".csv", ".png"):
            shutil.copy2(path, args.dest / path.name)
    sections = []
    for name in present:
        text = (args.source / f"{name}.md").read_text()
        figures = [f"![{figure}]({figure}.png)" for figure in FIGURES.get(name, [])
                   if (args.source / f"{figure}.png").exists()]
        sections.append(text.replace("\n# ", "\n## ").replace("# ", "## ", 1)
                        + ("\n" + "\n\n".join(figures) + "\n" if figures else ""))
    index = ("# Results\n\nCopied from the experiment folder by `experiments/publish_results.py`;"
             " every table and figure below was written by `python -m roar_lab.experiments`.\n\n")
    (args.dest / "README.md").write_text(index + "\n".join(sections))
    print(f"published {len(present)} results to {args.dest}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
