"""Sphinx configuration of the formation site (``make reports``; ``make check-site`` checks it).

The reports (``reports/*.py``, jupytext percent scripts, reached through the ``docs/reports``
link) are executed by myst-nb on every build; each saves its figures under
``$FORMATION_REPORT_DIR/NAME/`` (default ``build/reports``) and displays them, so every figure
is inline in its page too. The API reference comes from the numpydoc docstrings. No page loads
anything from the network: the theme (furo) ships its assets, and no page uses MathJax.
"""

import os
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))  # `import formation` and `import derivations` from the checkout

# The report kernels inherit this environment: repo-root imports, where figures go, no display.
os.environ["PYTHONPATH"] = os.pathsep.join(filter(None, [str(ROOT), os.environ.get("PYTHONPATH")]))
os.environ.setdefault("FORMATION_REPORT_DIR", str(ROOT / "build" / "reports"))
os.environ.setdefault("MPLBACKEND", "Agg")

import formation  # noqa: E402

project = "formation"
author = "the formation developers"
copyright = "the formation developers"
release = version = formation.__version__

extensions = [
    "myst_nb",
    "sphinx.ext.autodoc",
    "sphinx.ext.autosummary",
    "sphinx.ext.viewcode",
    "numpydoc",
]
# "*.py" is this file and the site tools beside it; the reports are reports/*.py
exclude_patterns = ["*.py", "_templates", "reports/__pycache__"]
root_doc = "index"

# Reports: jupytext percent scripts, executed on every build; an error fails the build.
nb_custom_formats = {".py": ["jupytext.reads", {"fmt": "py:percent"}]}
nb_execution_mode = "force"
nb_execution_timeout = 1800
nb_execution_raise_on_error = True
nb_execution_show_tb = True
nb_merge_streams = True
nb_kernel_rgx_aliases = {".*": "python3"}
myst_enable_extensions = ["colon_fence"]
myst_heading_anchors = 3

# API reference: one page a module, its __all__ in numpydoc form.
autosummary_generate = True
templates_path = ["_templates"]
# packages whose __all__ only re-exports names documented in their defining modules
autosummary_context = {"reexporting": ["formation", "formation.plots", "formation.physics"]}
autodoc_default_options = {"members": True, "member-order": "bysource"}
autodoc_typehints = "none"  # numpydoc's Parameters sections carry the types
numpydoc_show_class_members = False
numpydoc_class_members_toctree = False
numpydoc_xref_param_type = False

html_theme = "furo"
html_title = f"formation {release}"
html_show_sourcelink = False
html_copy_source = False
