"""Sphinx configuration of the API reference: ``sphinx-build -W docs/api docs/api/_build``."""

project = "inspectsdk"
author = "the inspectsdk developers"
extensions = ["sphinx.ext.autodoc", "sphinx.ext.napoleon"]
autodoc_default_options = {"members": True, "show-inheritance": True}
autodoc_member_order = "bysource"
autodoc_inherit_docstrings = False  # Gymnasium's own docstrings are not ours to check
autodoc_typehints = "none"  # the signatures say the types; the docstrings say the units
napoleon_google_docstring = True
napoleon_numpy_docstring = False
napoleon_use_ivar = True  # dataclass "Attributes:" as fields, not duplicate entries
html_theme = "alabaster"
exclude_patterns = ["_build"]
