"""The public API of ``spinlin``: every exported name resolves, lazily, to its layer's object."""

import subprocess
import sys

import pytest

import spinlin


@pytest.mark.parametrize("name", [n for n in spinlin.__all__ if n != "__version__"])
def test_public_name_resolves_to_its_module(name):
    obj = getattr(spinlin, name)
    module = spinlin._EXPORTS[name]
    assert obj.__module__.startswith(f"spinlin.{module.split('.')[0]}")
    assert (obj.__doc__ or "").strip(), f"{name} has no docstring"


def test_unknown_name_is_an_attribute_error():
    with pytest.raises(AttributeError, match="no attribute 'quat_conj'"):
        spinlin.quat_conj  # noqa: B018 (removed dead name)


def _loaded_after(statement: str) -> set[str]:
    code = f"import sys; {statement}; print('\\n'.join(sorted(sys.modules)))"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    return set(out.split())


def test_import_spinlin_is_light():
    loaded = _loaded_after("import spinlin")
    assert {m for m in loaded if m.startswith("spinlin")} == {"spinlin", "spinlin._version"}
    assert not loaded & {"scipy", "control", "numba", "matplotlib", "cvxpy"}


def test_sweep_runner_does_not_load_the_package():
    # issue #9: worker processes import the generic runner; it must not pull in the pipeline
    loaded = _loaded_after("import spinlin.studies.sweep")
    # base modules only (_version, and _io for the atomic-write helpers: standard library)
    assert {m for m in loaded if m.startswith("spinlin")} == {"spinlin", "spinlin._version", "spinlin._io",
                                                             "spinlin.studies",
                                                             "spinlin.studies.sweep", "spinlin.studies.sweep_records",
                                                             "spinlin.studies.sweep_executors"}
    assert not loaded & {"scipy", "control", "numba", "matplotlib"}


def test_quick_start_names():
    # README Quick start: the pipeline through the top-level names only
    v = spinlin.monospinner()
    h = spinlin.solve_hover(v)
    m = spinlin.linearize(v, h, reduced=True)
    rep = spinlin.analyze(m)
    assert rep.controllable and rep.margin == pytest.approx(spinlin.pbh(m.A, m.B).margin, rel=0, abs=0)
    # the verdict is far from the threshold (the printed margin itself is checked against the README's output
    # by test_readme_quick_start_prints_what_it_says)
    assert rep.margin > 1e6 * rep.tol


def test_analyze_of_a_discrete_model_uses_the_unit_disc(mono, mono_hover):
    import dataclasses

    import numpy as np

    d = spinlin.discretize(spinlin.linearize(mono, mono_hover, reduced=True), 1e-3)
    assert spinlin.analyze(d).margin == spinlin.pbh(d.A, d.B, discrete=True).margin
    # an uncontrolled, stable discrete system (z = 0.5): stabilisable in the unit disc; read as a
    # continuous system its modes would have Re = 0.5 >= 0 and it would not be
    n = d.A.shape[0]
    still = dataclasses.replace(d, A=0.5 * np.eye(n), B=np.zeros_like(d.B))
    rep = spinlin.analyze(still)
    assert rep.stabilizable and not rep.controllable
    assert not spinlin.pbh(still.A, still.B, discrete=False).stabilizable


def test_readme_quick_start_prints_what_it_says(capsys):
    # the README's first example and the output it shows (SPEC §2.1 hover, PBH margin, LQR gain)
    import re
    from pathlib import Path

    text = (Path(__file__).resolve().parents[1] / "README.md").read_text()
    section = text[text.index("## Quick start"):]
    code = re.search(r"```python\n(.*?)```", section, re.S).group(1)
    shown = re.search(r"```text\n(.*?)```", section, re.S).group(1)
    exec(compile(code, "README.md", "exec"), {})
    assert capsys.readouterr().out == shown


def test_readme_second_example_runs(capsys):
    import re
    from pathlib import Path

    text = (Path(__file__).resolve().parents[1] / "README.md").read_text()
    section = text[text.index("Closed loop and saturation"):]
    code = re.search(r"```python\n(.*?)```", section, re.S).group(1)
    exec(compile(code, "README.md", "exec"), {})
    lines = capsys.readouterr().out.splitlines()
    assert lines[0].startswith("[0] ")  # ExitStatus.COMPLETED
    assert float(lines[0].split()[1]) < 0.01  # m: LQR holds the hover under SPEC §5 noise
    assert lines[1] == "-3.67"  # Zhang2019 (54), SPEC §5: about -3.7 at 0.2 N
    assert lines[2].startswith("[ True]")
