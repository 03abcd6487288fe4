"""Regenerates the committed MJCF files in models/ from DeltaGeometry (the one source of truth)."""

from pathlib import Path

from delta_arc.robot import mjcf


def main() -> None:
    out = Path(__file__).resolve().parent.parent / "models"
    for path in mjcf.write_models(out):
        print(f"wrote {path}")


if __name__ == "__main__":
    main()
