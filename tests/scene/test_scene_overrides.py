"""Scene-field overrides (``--set numerics.pressure_preconditioner=slab``): conversion to the
field's annotated type, the scene's own validation, unknown names, absent optional parts,
and the command line (one line, exit 2, for every bad input)."""
import subprocess
import sys

import pytest

from warpvofdp.drivers.run import InputError, build_scene, describe_case, load_case
from warpvofdp.scene import Domain, Fluid, Scene, SceneError, Sphere, SurfaceTensionOptions, TimeControl
from warpvofdp.scene.params import ParameterError, apply_scene_overrides, parse_assignments, scene_fields


def bubble_scene(**kw):
    return Scene(name="b", domain=Domain((0.01, 0.01, 0.02), (4, 4, 8)), liquid=Fluid(1000.0, 1e-3),
                 gas=Fluid(1.0, 1e-5), interface=(Sphere((0.005, 0.005, 0.005), 0.002),),
                 time=TimeControl(end_time=0.01), **kw)


def test_each_field_type_is_converted():
    scene = apply_scene_overrides(bubble_scene(), {
        "numerics.pressure_preconditioner": "slab", "numerics.pressure_max_iter": "77",
        "numerics.viscous_rtol": "1e-9", "time.cfl": "0.25", "time.dt": "2e-4", "gravity": "0, 0, -1.5",
        "output.field_interval": "none", "liquid.density": "998.2"})
    assert scene.numerics.pressure_preconditioner == "slab" and scene.numerics.pressure_max_iter == 77
    assert scene.numerics.viscous_rtol == 1e-9 and scene.time.cfl == 0.25 and scene.time.dt == 2e-4
    assert scene.gravity == (0.0, 0.0, -1.5) and scene.output.field_interval is None
    assert scene.liquid.density == 998.2
    assert scene.domain == bubble_scene().domain   # nothing else moved


def test_an_absent_optional_part_is_built_from_its_defaults():
    scene = apply_scene_overrides(bubble_scene(surface_tension=0.07), {"surface.surface_force": "balanced"})
    assert scene.surface == SurfaceTensionOptions(surface_force="balanced")
    assert apply_scene_overrides(bubble_scene(), {"vof.normal": "myc"}).vof.normal == "myc"


@pytest.mark.parametrize("path, text, match", [
    ("numerics.pressure_preconditioner", "slob", "must be one of multigrid, slab, jacobi"),
    ("numerics.pressure_max_iter", "7.5", "expected int"),
    ("time.cfl", "fast", "expected float"),
    ("gravity", "0,1", "three numbers"),
])
def test_unconvertible_text_names_the_field(path, text, match):
    with pytest.raises(ParameterError, match=match) as err:
        apply_scene_overrides(bubble_scene(), {path: text})
    assert err.value.name == path


def test_the_scene_validates_an_overridden_value():
    with pytest.raises(SceneError) as err:
        apply_scene_overrides(bubble_scene(), {"numerics.pressure_rtol": "-1"})
    assert err.value.field == "numerics.pressure_rtol"


def test_unknown_names_list_the_valid_ones():
    with pytest.raises(ParameterError) as err:
        apply_scene_overrides(bubble_scene(), {"numerics.presure_rtol": "1e-8"})
    assert "valid names in numerics:" in str(err.value) and "numerics.pressure_rtol" in str(err.value)
    with pytest.raises(ParameterError) as err:
        apply_scene_overrides(bubble_scene(), {"nmerics.pressure_rtol": "1e-8"})
    assert "numerics.*" in str(err.value) and "time.*" in str(err.value)


def test_a_scene_without_particles_has_no_particle_fields():
    fields = scene_fields(bubble_scene())
    assert "numerics.precision" in fields and not any(p.startswith("particles.") for p in fields)


def test_a_name_set_twice_is_refused():
    with pytest.raises(ParameterError, match="set twice"):
        parse_assignments(["time.cfl=0.3", "time.cfl=0.4"])


def test_case_parameters_and_scene_fields_together():
    case = load_case("cases/duct_flow.py")
    scene, p = build_scene(case, {"resolution": "4", "numerics.precision": "float64",
                                  "numerics.pressure_preconditioner": "jacobi"})
    assert p.resolution == 4 and scene.domain.cells[0] == 4
    assert scene.numerics.precision == "float64" and scene.numerics.pressure_preconditioner == "jacobi"
    with pytest.raises(InputError, match="numerics.precision"):
        build_scene(case, {"numerics.precision": "float16"})
    listing = describe_case(case)
    assert "resolution" in listing and "numerics.pressure_preconditioner" in listing
    assert "study refines: resolution" in listing


def run_cli(*args):
    return subprocess.run([sys.executable, "-m", "warpvofdp", *args], capture_output=True, text=True, timeout=600)


def test_cli_misspelt_scene_field_is_one_line_and_exit_2(tmp_path):
    r = run_cli("cases/single_bubble.py", "--set", "numerics.pressure_precondtioner=slab", "--out", str(tmp_path),
                "--quiet")
    assert r.returncode == 2
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: numerics.pressure_precondtioner")
    assert "numerics.pressure_preconditioner" in lines[0]
    assert not any(tmp_path.iterdir())   # refused before any output


def test_cli_study_refuses_a_case_that_names_no_study_parameter(tmp_path):
    r = run_cli("study", "cases/granular_box.py", "--resolutions", "2", "3", "--out", str(tmp_path / "s"))
    assert r.returncode == 2 and "STUDY_PARAMETER" in r.stderr


def test_cli_runs_the_bubble_with_the_slab_preconditioner(tmp_path):
    """A solver setting no case declares, from the command line: the run completes and its file
    records the setting (the slab preconditioner's iterations differ from multigrid's)."""
    import h5py
    import json

    r = run_cli("cases/single_bubble.py", "--set", "numerics.pressure_preconditioner=slab", "--set", "resolution=10",
                "--end-time", "0.02", "--no-rrd", "--quiet", "--out", str(tmp_path))
    assert r.returncode == 0, r.stderr
    with h5py.File(tmp_path / "single_bubble.h5") as f:
        assert json.loads(f.attrs["scene"])["numerics"]["pressure_preconditioner"] == "slab"
        assert f["diagnostics/pressure_iterations"][()].max() > 0
