"""``python -m derivations``: regenerate formation/_generated from the sympy derivations."""

from derivations.generate import write

if __name__ == "__main__":
    for path in write():
        print(f"wrote {path}")
