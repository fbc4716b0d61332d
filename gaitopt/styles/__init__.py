"""Styles: how a gait looks, named.

:mod:`gaitopt.styles.catalogue` holds the study's six walking verbs (drag, lope, saunter, shuffle,
skim, stagger) with the meanings and training sentences its viewers were shown; the rest of this
package measures gaits against them:

- :mod:`~gaitopt.styles.descriptors` — numbers for how a gait looks (stored in libraries);
- :mod:`~gaitopt.styles.rules` — each label as a scored rule over descriptors (add your own);
- :mod:`~gaitopt.styles.ranking` — a library's verified gaits ranked per label;
- :mod:`~gaitopt.styles.palette` — the k most distinct verified gaits, figure and gallery;
- :mod:`~gaitopt.styles.synthesis` — style and Laban Effort cost terms, recipes per label;
- :mod:`~gaitopt.styles.stylemap` — a 2-D map of a library's styles;
- :mod:`~gaitopt.cli.styles` — ``gaitopt styles``, ``gaitopt palette``, ``solve --style/--effort``.

Submodules are imported on use: reading a library needs none of them but the descriptors' names.
"""

from gaitopt.styles.catalogue import CATALOGUE, Label, label

__all__ = ["CATALOGUE", "Label", "label"]
