"""``icebond macro shaft`` and ``icebond macro run``: outputs, headers, one-line errors."""

import csv
import xml.etree.ElementTree as ET

import numpy as np
import pytest
from cards import NORTON_CARD  # tests/cards.py

from icebond.macro import closed_forms as cf
from icebond.macro.cli import main

CARD = (
    NORTON_CARD
    + """[strength]
sigma_0 = 5.0e6
rate_0 = 1.0e-3
k = 0.1
[provenance]
note = "hand-written test card"
"""
)


@pytest.fixture
def card(tmp_path):
    p = tmp_path / "card.toml"
    p.write_text(CARD)
    return p


def _rows(path):
    with open(path) as fh:
        return list(csv.reader(fh))


def test_shaft_command_outputs(tmp_path, card, capsys):
    out = tmp_path / "shaft"
    rc = main(
        [
            "shaft",
            "--card",
            str(card),
            "--inner-radius",
            "1",
            "--outer-radius",
            "2",
            "--pressure",
            "1e6",
            "--duration",
            "1e5",
            "--out",
            str(out),
            "--radial-elements",
            "8",
        ]
    )
    assert rc == 0
    conv = _rows(out / "convergence.csv")
    assert conv[0] == ["time_s", "convergence_m"]
    t, c = np.array(conv[1:], dtype=float).T
    assert t[0] == 0 and t[-1] == pytest.approx(1e5)
    assert c[0] == pytest.approx(-cf.lame_displacement(1, 2, 1e6, 3e8, 0.3, 1.0), rel=0.01)
    assert np.all(np.diff(c) > 0)  # creep convergence grows, positive inward
    prof = _rows(out / "profile.csv")
    assert prof[0] == ["r_m", "sigma_r_Pa", "sigma_theta_Pa", "sigma_z_Pa", "eq_creep_strain"]
    p = np.array(prof[1:], dtype=float)
    assert p[0, 0] == pytest.approx(1.0) and p[-1, 0] == pytest.approx(2.0)
    assert p[-1, 1] == pytest.approx(-1e6, rel=0.03) and abs(p[0, 1]) < 0.05e6
    assert np.all(p[:, 2] < 0) and np.all(p[:, 4] > 0)  # compressive hoop stress, creep everywhere
    for name in ("fields.pvd", "convergence.png", "profile.png", "design.json"):
        assert (out / name).stat().st_size > 0
    files = [ds.get("file") for ds in ET.parse(out / "fields.pvd").getroot().iter("DataSet")]
    assert len(files) >= 2 and all((out / f).exists() for f in files)
    import pyvista as pv

    grid = pv.read(out / files[-1])
    for key in ("displacement", "stress", "von_mises", "mean_stress", "creep_strain", "eq_creep_strain", "utilisation"):
        assert key in grid.point_data and key in grid.cell_data or key == "displacement"
    assert grid.cell_data["stress"].shape[1] == 9
    assert "lame clapeyron thickness" in capsys.readouterr().out
    assert not [f for f in out.iterdir() if f.name.startswith(".")]


def test_shaft_axisymmetric_matches_plane_strain(tmp_path, card):
    args = [
        "--card",
        str(card),
        "--inner-radius",
        "1",
        "--outer-radius",
        "2",
        "--pressure",
        "1e6",
        "--duration",
        "1e5",
        "--radial-elements",
        "8",
    ]
    assert main(["shaft", *args, "--out", str(tmp_path / "ps")]) == 0
    assert main(["shaft", *args, "--out", str(tmp_path / "ax"), "--axisymmetric-height", "0.25"]) == 0
    c_ps = np.array(_rows(tmp_path / "ps" / "convergence.csv")[1:], dtype=float)[-1, 1]
    c_ax = np.array(_rows(tmp_path / "ax" / "convergence.csv")[1:], dtype=float)[-1, 1]
    assert c_ax == pytest.approx(c_ps, rel=0.02)


@pytest.mark.parametrize(
    "argv, fragment",
    [
        (["--inner-radius", "2", "--outer-radius", "1"], "outer_radius = 1.0: expected a radius > inner_radius"),
        (["--inner-radius", "1", "--outer-radius", "2", "--pressure", "-1"], "pressure = -1.0"),
    ],
)
def test_shaft_bad_input_one_line(tmp_path, card, capsys, argv, fragment):
    base = {"--inner-radius": "1", "--outer-radius": "2", "--pressure": "1e6", "--duration": "10"}
    for k, v in zip(argv[::2], argv[1::2]):
        base[k] = v
    rc = main(["shaft", "--card", str(card), "--out", str(tmp_path / "x"), *[x for kv in base.items() for x in kv]])
    err = capsys.readouterr().err.strip()
    assert rc == 2 and fragment in err and "\n" not in err


def test_bad_card_one_line(tmp_path, capsys):
    bad = tmp_path / "bad.toml"
    bad.write_text(CARD.replace("n = 3.0", "n = -0.2"))
    rc = main(
        [
            "shaft",
            "--card",
            str(bad),
            "--inner-radius",
            "1",
            "--outer-radius",
            "2",
            "--pressure",
            "1e6",
            "--duration",
            "10",
            "--out",
            str(tmp_path / "x"),
        ]
    )
    err = capsys.readouterr().err.strip()
    assert rc == 2 and "norton.n = -0.2: expected a finite stress exponent n > 0" in err and "\n" not in err


def test_run_custom_model_from_gmsh_file(tmp_path, card):
    """A custom axisymmetric model whose mesh comes from a Gmsh file through meshio."""
    from icebond.macro import meshes

    meshes.rectangle(1.0, 2.0, 0.0, 0.25, 6, 1).save(str(tmp_path / "ring.msh"))
    (tmp_path / "model.toml").write_text("""model = "custom"
[custom]
formulation = "axisymmetric"
order = 2
duration = 1.0e5
mesh = { file = "ring.msh" }
dirichlet = [ { boundary = "bottom", components = ["z"] }, { boundary = "top", components = ["z"] } ]
pressure = [ { boundary = "right", value = 1.0e6, amplitude = [[0.0, 0.0], [1000.0, 1.0]] } ]
[custom.time]
creep_increment = 1e-3
""")
    assert main(["run", str(tmp_path / "model.toml"), "--card", str(card), "--out", str(tmp_path / "o")]) == 0
    rows = np.array(_rows(tmp_path / "o" / "history.csv")[1:], dtype=float)
    assert rows[0, 1] == 0.0  # ramp starts from zero load
    assert np.any(np.isclose(rows[:, 0], 1000.0))  # the ramp end is a step boundary
    assert rows[-1, 3] > 0
    assert (tmp_path / "o" / "run.json").exists() and (tmp_path / "o" / "fields.pvd").exists()


@pytest.mark.parametrize(
    "text, fragment",
    [
        ('model = "tunnel"\n', "model = 'tunnel': expected one of shaft, silo, custom"),
        (
            'model = "shaft"\n[shaft]\ninner_radius = 1.0\nouter_radius = 2.0\nduration = 1.0\n',
            "key shaft.pressure is missing",
        ),
        (
            'model = "shaft"\n[shaft]\ninner_radius = "one"\nouter_radius = 2.0\npressure = 1.0\nduration = 1.0\n',
            "shaft.inner_radius = 'one': expected a number",
        ),
        (
            'model = "silo"\n[silo]\nradius = 1.0\nheight = 2.0\ndensity = 1.0\nwall_friction = 0.3\n'
            "duration = 1.0\ncolour = 1\n",
            "unknown key silo.colour = 1",
        ),
        (
            'model = "custom"\n[custom]\nformulation = "axisymmetric"\nduration = 1.0\n'
            'mesh = { generator = "rectangle", x = [1.0, 2.0], y = [0.0, 1.0], n = [2, 2] }\n'
            'pressure = [ { boundary = "outside", value = 1.0 } ]\n',
            "boundary 'outside' is not in the mesh",
        ),
        (
            'model = "shaft"\n[shaft]\ninner_radius = 1.0\nouter_radius = 2.0\ndepth = 100.0\nduration = 1.0\n',
            "key shaft.unit_weight is missing",
        ),
    ],
)
def test_run_bad_model_one_line(tmp_path, card, capsys, text, fragment):
    (tmp_path / "m.toml").write_text(text)
    rc = main(["run", str(tmp_path / "m.toml"), "--card", str(card), "--out", str(tmp_path / "o")])
    err = capsys.readouterr().err.strip()
    assert rc == 2 and fragment in err and "\n" not in err, err


def test_run_shaft_model_with_earth_pressure_from_depth(tmp_path, card):
    (tmp_path / "m.toml").write_text(
        'model = "shaft"\n[shaft]\ninner_radius = 1.0\nouter_radius = 2.0\n'
        "depth = 50.0\nunit_weight = 2.0e4\nlateral_ratio = 1.0\n"
        "duration = 1.0e4\nradial_elements = 6\n"
    )
    assert main(["run", str(tmp_path / "m.toml"), "--card", str(card), "--out", str(tmp_path / "o")]) == 0
    import json

    design = json.loads((tmp_path / "o" / "design.json").read_text())["design"]
    assert design["pressure_Pa"] == pytest.approx(1e6)


def test_shaft_with_hardening_card_reports_the_stationary_creep(tmp_path, capsys):
    """A strain-hardening card (n = 0.4, α = 0.4) has no steady creep rate: design.json gives the
    stationary solution's creep (closed_forms.norton_tube_creep_convergence) and its rate at the end
    instead, and the deformation criterion uses it; the FEM creeps past the glassy Lamé value."""
    import json

    text = CARD.replace("A = 1.0e-26\nn = 3.0", "A = 1.0e-11\nn = 0.4\nhardening = 0.4")
    (tmp_path / "h.toml").write_text(text)
    out = tmp_path / "h"
    rc = main(
        [
            "shaft",
            "--card",
            str(tmp_path / "h.toml"),
            "--inner-radius",
            "1",
            "--outer-radius",
            "2",
            "--pressure",
            "1e6",
            "--duration",
            "1e5",
            "--out",
            str(out),
            "--radial-elements",
            "6",
        ]
    )
    assert rc == 0 and "deformation criterion thickness" in capsys.readouterr().out
    d = json.loads((out / "design.json").read_text())["design"]
    assert "steady_convergence_rate_m_per_s" not in d
    u_cr = cf.norton_tube_creep_convergence(1.0, 2.0, 1e6, 1e-11, 0.4, 1e5, 0.4)
    u_el = -cf.lame_displacement(1.0, 2.0, 1e6, 3e8, 0.3, 1.0)
    assert d["stationary_creep_convergence_m"] == pytest.approx(u_cr, rel=1e-12)
    assert d["stationary_convergence_rate_at_end_m_per_s"] == pytest.approx(u_cr / (1.4 * 1e5), rel=1e-12)
    assert d["estimate_convergence_m"] == pytest.approx(u_el + u_cr, rel=1e-12)
    assert d["fem_convergence_m"] > 1.5 * u_el
