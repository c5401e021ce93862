"""The documentation's own tooling: tables generated from the code, and checks that keep the pages true.

- :mod:`sitl.docs.tables` writes the tables a page holds between
  ``<!-- BEGIN GENERATED name ... -->`` and ``<!-- END GENERATED name -->``
  (the parameter tables, from the parameter declarations);
- :mod:`sitl.docs.check` finds what a page names that is not there: a
  repository path, a Python name, a parameter default stated otherwise than
  declared, and words that speak of how the project was made instead of what
  it is.

``python -m sitl.docs`` rewrites the generated tables; ``python -m sitl.docs
--check`` changes nothing and exits 1 with one line per finding. Both work on
a checkout (the README, ``CHANGELOG.md`` and ``docs/`` beside the packages).
"""

__all__: list[str] = []
