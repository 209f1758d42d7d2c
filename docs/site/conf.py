"""Sphinx configuration of the redundant-avoid documentation site (docs/site/).

Build: ``bash scripts/setup.sh docs && .venv/bin/sphinx-build -W -n -b html docs/site docs/_build``. Offline: no
intersphinx, no remote assets. The env, leaderboard and CLI pages are generated into ``generated/`` by the local
extension ``_ext/generate_pages.py`` at the start of every build, from the code itself (``LEVELS``, the env's
docstring, ``docs/figures/leaderboard.json``, the argparse parsers), so they cannot drift from it.
"""

import sys
from pathlib import Path

SITE = Path(__file__).resolve().parent
ROOT = SITE.parents[1]
sys.path[:0] = [str(ROOT), str(SITE / "_ext")]

project = "redundant-avoid"
author = "redundant-avoid contributors"
copyright = "the redundant-avoid contributors, MIT licence"
release = "0.1.0"

extensions = [
    "myst_parser",
    "sphinx.ext.autodoc",
    "sphinx.ext.napoleon",
    "generate_pages",
]
source_suffix = {".md": "markdown"}
root_doc = "index"
exclude_patterns = ["_build", "generated/include/*"]
myst_enable_extensions = ["colon_fence", "deflist"]
# Anchors for every heading down to ####, so [text](page.md#a-heading) links are checked by -n.
myst_heading_anchors = 4
# ref.python: "more than one target found" for a short name that two modules share (kernels.end_effector and
# end_effector); Sphinx still links the first, and a missing target stays an error.
suppress_warnings = ["myst.header", "ref.python"]

# "--option" in prose stays two hyphens (no en dash), quotes stay straight.
smartquotes = False

html_theme = "furo"
html_title = "redundant-avoid"
html_static_path = ["_static"]
html_css_files = ["custom.css"]
html_theme_options = {"sidebar_hide_name": False, "navigation_with_keys": True}
html_last_updated_fmt = None
html_show_sourcelink = False

# autodoc: signatures as written (typed), members in source order; the API page lists what is documented.
autodoc_member_order = "bysource"
autodoc_typehints = "signature"
autodoc_default_options = {"members": True, "undoc-members": False, "show-inheritance": False}
autodoc_mock_imports = ["ray"]
# Gymnasium's own docstrings (Env.step, ...) are not ours to check.
autodoc_inherit_docstrings = False
# The docstrings are Google style (Args:, Returns:).
napoleon_google_docstring = True
napoleon_numpy_docstring = False
# An "Attributes:" section as fields of its class, not as second attribute entries beside autodoc's own.
napoleon_use_ivar = True

# nitpicky (-n): every reference must resolve. Types from other libraries cannot (no intersphinx: the build is
# offline), so their names are accepted as they are; everything of this project must resolve.
nitpicky = True
nitpick_ignore_regex = [
    (r"py:.*", r"(numpy|np|numpy\.typing|gymnasium|gym|torch|stable_baselines3|gtsam|numba|pygame|ray|"
               r"safetensors|matplotlib|collections|collections\.abc|typing|typing_extensions|argparse|"
               r"pathlib|os|io|dataclasses|enum|concurrent|multiprocessing|json|types)(\..*)?"),
    (r"py:.*", r"(NDArray|ArrayLike|FloatArray|IntArray|BoolArray|Path|Any|Callable|Sequence|Mapping|Iterator|"
               r"Iterable|Generator|Literal|Self|Optional|Union|TypeVar|ClassVar|Protocol|SupportsFloat|"
               r"PathLike|np\.\w+|npt\.\w+|numpy\.\w+|VecEnv|VecEnvWrapper|BaseCallback|Box|Env|VectorEnv|"
               r"ActType|ObsType|RenderFrame|AutoresetMode|EnvSpec|float64|float32|int64|bool_|dtype|"
               r"ndarray|Generator\[.*\]|T|_T|\w+_co)"),
    # a type written in a docstring as prose or with brackets ("tuple[float, float]", "(N, 6) array")
    (r"py:.*", r".*[\[\] (),].*"),
    # private names, and module constants without a doc comment (autodoc lists only documented members)
    (r"py:.*", r"(.*\.)?_\w+(\..*)?"),
    (r"py:data", r"(.*\.)?[A-Z][A-Z0-9_]*"),
    # instance attributes named in docstrings (env.config, env.render_mode, ...): not autodoc objects
    (r"py:attr", r"_?\w+"),
    (r"py:class", r"\w+_space"),
    (r"py:.*", r"(int|float|str|bool|bytes|dict|list|tuple|set|frozenset|object|type|None|callable|optional|"
               r"array|array-like|sequence|mapping|iterable|default|shape|of)"),
]
