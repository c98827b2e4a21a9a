from pathlib import Path

import numpy as np
from PIL import Image

from missions.build import build_terrain
from missions.config import load_mission

QUICK = Path(__file__).parents[2] / "missions" / "configs" / "quickstart.toml"


def _field_image(path, green_cols):
    rgb = np.full((80, 80, 3), 60, np.uint8)
    rgb[:, :green_cols] = (40, 200, 40)
    Image.fromarray(rgb).save(path)


def test_an_image_s_terrain_is_read_again_only_when_the_file_changes(tmp_path):
    image = tmp_path / "field.png"
    _field_image(image, 20)
    cfg = load_mission(QUICK, ["field.terrain=image", f"field.image='{image}'", "field.cells=40"])
    rng = np.random.default_rng(0)
    first = build_terrain(cfg, rng)
    assert first.mean() == 0.25 and first[:, :10].all()
    first[...] = 0  # a copy: the next run's terrain is not this one's
    again = build_terrain(cfg, rng)
    assert again.mean() == 0.25 and again.flags.writeable

    _field_image(image, 60)  # the same path, other pixels (and another size on disk)
    changed = build_terrain(cfg, rng)
    assert changed.mean() == 0.75
