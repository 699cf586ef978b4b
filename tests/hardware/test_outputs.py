"""The written files: closed manifold STL that fit the bed, 3MF and STEP that load back, a
BOM whose masses add up to the paper's links, the CLI, and the committed paper set."""

from __future__ import annotations

import csv
from pathlib import Path

import pytest
import trimesh
from build123d import Mesher, import_step
from dummyarm.cli import main
from dummyarm.hardware.export import build_dir, process_locale_kept
from dummyarm.hardware.paper_set import write_paper_set

REPO = Path(__file__).resolve().parents[2]
COMMITTED_SET = REPO / "hardware" / "stl"
SIZE = (330.0, 180.0)


@pytest.fixture(scope="module")
def built(models, tmp_path_factory):
    out = tmp_path_factory.mktemp("hw")
    model = models[SIZE]
    build_dir(model, out)
    return model, out


def test_every_part_is_written_in_three_formats_with_bom_and_renders(built):
    model, out = built
    for name in model.parts:
        for ext in ("stl", "3mf", "step"):
            assert (out / f"{name}.{ext}").stat().st_size > 0
    assert (out / "bom.csv").exists()
    pngs = sorted(out.glob("render_*.png"))
    assert len(pngs) >= 3
    assert all(p.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" for p in pngs)
    assert not list(out.glob(".build-*")), "staging folder left behind"


def test_every_stl_is_a_closed_manifold_that_fits_the_bed(built, params):
    model, out = built
    bed = [float(v) for v in params.print["bed_mm"]]
    for name, pp in model.parts.items():
        mesh = trimesh.load(out / f"{name}.stl", force="mesh")
        assert mesh.is_watertight and mesh.is_volume, name
        assert mesh.volume == pytest.approx(pp.solid.volume, rel=0.02), name
        lo, hi = mesh.bounds
        assert lo[2] == pytest.approx(0.0, abs=1e-6), f"{name} does not rest on the bed"
        assert (lo >= -1e-6).all() and (hi <= [b + 1e-6 for b in bed]).all(), f"{name} is {hi - lo}"


def test_3mf_and_step_load_back_with_the_parts_volume(built):
    model, out = built
    for name in ("humerus_shaft", "forearm", "shoulder_rotation_block"):
        solid = model.parts[name].solid
        with process_locale_kept():
            shapes = Mesher().read(str(out / f"{name}.3mf"))
        assert len(shapes) == 1
        assert shapes[0].volume == pytest.approx(solid.volume, rel=0.02), name
        step = import_step(out / f"{name}.step")
        assert step.volume == pytest.approx(solid.volume, rel=1e-6), name


def test_bom_rows_add_up_to_the_paper_masses_and_say_where_print_figures_come_from(built, params):
    """Printed parts (with filament and time), bought parts and lead shot, per link."""
    model, out = built
    with (out / "bom.csv").open(encoding="utf-8") as f:
        rows = list(csv.DictReader(f))
    printed = [r for r in rows if r["part"].endswith("(printed)")]
    assert len(printed) == len(model.parts)
    for r in printed:
        assert r["printed_figures_from"] == "model"
        assert float(r["filament_m"]) > 0 and float(r["print_time_h"]) > 0, r["part"]
        assert "3 perimeters" in r["source_or_print_settings"] and "gyroid" in r["source_or_print_settings"]
    for link, target in (("upper_arm", params.m1_kg), ("forearm", params.m2_kg)):
        total = sum(float(r["mass_kg"]) for r in rows if r["link"] == link)
        shot = sum(float(r["mass_kg"]) for r in rows if r["link"] == link and "lead shot" in r["part"])
        assert shot > 0
        assert total == pytest.approx(target, rel=0.01), link


def test_cli_rejects_sizes_out_of_range_and_writes_nothing(tmp_path, capsys):
    out = tmp_path / "out"
    assert main(["hardware", "build", "--l1", "400", "--l2", "200", "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert "l1 = 400 mm is outside" in err and "250..350" in err
    assert main(["hardware", "build", "--l1", "300", "--l2", "150", "--out", str(out)]) == 2
    assert "l2 = 150 mm" in capsys.readouterr().err
    assert not out.exists()


@pytest.mark.parametrize("option", ["--out", "--paper-set"])
def test_cli_refuses_an_output_folder_that_is_a_file(tmp_path, capsys, option):
    out = tmp_path / "notes.txt"
    out.write_text("kept\n")
    assert main(["hardware", "build", option, str(out)]) == 2
    assert f"{option} {out} exists and is not a folder" in capsys.readouterr().err
    assert out.read_text() == "kept\n"


def test_build_with_a_slicer_that_is_not_installed_is_one_line_and_writes_nothing(
    tmp_path, capsys, monkeypatch
):
    monkeypatch.setenv("PATH", str(tmp_path))  # no prusa-slicer on it
    out = tmp_path / "out"
    assert main(["hardware", "build", "--slicer", "prusa", "--out", str(out)]) == 2
    assert "prusa-slicer is not installed" in capsys.readouterr().err
    assert not out.exists()


def test_an_open_surface_is_refused_not_written():
    from build123d import Box
    from dummyarm.errors import DummyarmError
    from dummyarm.hardware.mesh import to_mesh

    open_box = Box(10, 10, 10).faces()[:5]  # five faces of a cube: a box without its lid
    from build123d import Shell

    with pytest.raises(DummyarmError, match="not a closed manifold"):
        to_mesh(Shell(open_box), "open box")


def test_a_link_lighter_than_its_printed_parts_is_a_clear_error(params):
    import dataclasses

    from dummyarm.errors import DummyarmError
    from dummyarm.hardware.model import build_model

    with pytest.raises(DummyarmError, match="more than m1"):
        build_model(dataclasses.replace(params, m1_kg=0.05))


def mesh_signature(path: Path) -> tuple:
    m = trimesh.load(path, force="mesh")
    return (len(m.faces), round(m.volume, 1), round(m.area, 1), tuple(m.bounds.round(3).ravel()))


def test_committed_paper_set_matches_the_generator(paper, params, tmp_path):
    fresh = tmp_path / "stl"
    write_paper_set(params, fresh, paper, renders=False)
    committed = sorted(p.name for p in COMMITTED_SET.iterdir() if p.suffix in (".stl", ".csv"))
    assert committed == sorted(p.name for p in fresh.iterdir()), (
        "regenerate: dummyarm hardware build --paper-set hardware/stl"
    )
    for name in committed:
        if name.endswith(".csv"):
            assert (COMMITTED_SET / name).read_text() == (fresh / name).read_text(), name
        else:
            assert mesh_signature(COMMITTED_SET / name) == mesh_signature(fresh / name), name
