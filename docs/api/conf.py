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


def setup(app):
    """The ``inspectsdk-cli`` directive: each command's ``--help``, from the parser itself."""
    import os

    from docutils import nodes
    from docutils.parsers.rst import Directive

    class CliHelp(Directive):
        def run(self):
            from inspectsdk.cli.main import build_parser

            os.environ["COLUMNS"] = "100"  # argparse wraps to the terminal's width
            parser = build_parser()
            out = [nodes.literal_block(text=parser.format_help())]
            sub = next(a for a in parser._actions if a.__class__.__name__ == "_SubParsersAction")
            for name, command in sub.choices.items():
                section = nodes.section(ids=[f"cli-{name}"])
                section += nodes.title(text=f"inspectsdk {name}")
                section += nodes.literal_block(text=command.format_help())
                out.append(section)
            return out

    app.add_directive("inspectsdk-cli", CliHelp)
