"""Derive the equations of motion with sympy and write the compiled module.

Usage: ``python scripts/derive_dynamics.py`` (from the repository root).
"""

from pathlib import Path

from spacearm.models.derivation import generate_source

TARGET = Path(__file__).resolve().parents[1] / "src" / "spacearm" / "models" / "_generated.py"

if __name__ == "__main__":
    TARGET.write_text(generate_source())
    print(f"wrote {TARGET}")
