"""The README's Python example runs as written and measures the persistence length
of a grafted microtubule: lp = L^3/(3 <y^2>) equals EI/kBT within 4 SE (THEORY.md
section 3.1; exact by equipartition in the small-deflection regime)."""
import contextlib
import io
import re
from pathlib import Path

README = Path(__file__).resolve().parents[1] / "README.md"


def _python_block() -> str:
    blocks = re.findall(r"^```python\n(.*?)^```$", README.read_text(encoding="utf-8"),
                        flags=re.S | re.M)
    assert len(blocks) == 1, "README.md must hold exactly one ```python block (the example)"
    return blocks[0]


def test_readme_example_is_short_and_uses_the_public_namespace():
    code = [ln for ln in _python_block().splitlines() if ln.strip()]
    assert code[0] == "import polyfem as pf"
    assert len(code) <= 7
    assert not any(ln.startswith("from ") for ln in code)


def test_readme_example_runs_and_measures_ei_over_kt():
    namespace = {"__name__": "readme_example"}
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        exec(compile(_python_block(), str(README), "exec"), namespace)
    lp = namespace["sim"].summarize(namespace["result"].results)["tip"]["persistence_length"]
    assert str(lp["value"]) in out.getvalue()
    fil = namespace["fil"]
    ei_over_kt = float(fil.params[0, 2]) / namespace["model"].kT   # um
    assert abs(lp["value"] - ei_over_kt) <= 4 * lp["se"], (lp, ei_over_kt)
    assert lp["se"] < 0.1 * ei_over_kt
