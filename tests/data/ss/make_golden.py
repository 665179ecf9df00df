"""Writes tests/data/ss/deck.in, the golden SS deck (python tests/data/ss/make_golden.py from the repo root).

Run it again only when the SS deck changes on purpose, and say why in the commit."""

from pathlib import Path

from dem.ss import deck as ss_deck
from theory.kit.scene import Scene

SCENE = {"case": "SS", "name": "golden-ss", "I": 0.1, "e": 0.7, "mu": 0.5,
         "dem": {"n_spheres": 1000, "seed": 4242, "target_se": 0.01, "max_strain": 20.0}}

if __name__ == "__main__":
    scene = Scene.from_mapping(SCENE)
    (Path(__file__).parent / "deck.in").write_text(ss_deck.render_deck(ss_deck.plan(scene)))
