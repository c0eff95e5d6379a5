"""``python -m roar_lab.models --params``: one line ``name<TAB>parameters`` per registered model."""

import argparse

from .registry import MODELS, build_model, count_parameters


def main() -> None:
    parser = argparse.ArgumentParser(prog="python -m roar_lab.models", description=__doc__)
    parser.add_argument("--params", action="store_true", help="print every model's parameter count (frozen included)")
    args = parser.parse_args()
    if not args.params:
        parser.print_help()
        return
    for name in MODELS:
        print(f"{name}\t{count_parameters(build_model(name))}")


if __name__ == "__main__":
    main()
